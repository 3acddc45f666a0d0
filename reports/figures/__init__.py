"""The report's figures, rebuilt from the tidy table (rows of :data:`reports.gather.COLUMNS`),
one module per figure, each answering one question:

- :mod:`.main_comparison`: how does each method do per env (val satisfaction with its interval;
  median runtime with its interquartile range, the hardware named), the paper's numbers beside?
- :mod:`.encoders`: how far is each encoder from the reference encoder, paired (a forest plot)?
- :mod:`.templates_bars`: how does each method do per template?
- :mod:`.ode_steps`: what do fewer ODE steps cost?
- :mod:`.ood`: what do larger formulas cost, and does an encoder lose more than the reference?
- :mod:`.learning_curves`, :mod:`.satisfaction_curves`: how did training go?
- :mod:`.all_specs`: how much does keeping only the solved specifications flatter?
- :mod:`.scenes`: what do plans look like?

Each function takes the rows and an output folder, writes ``<name>.pdf`` and ``<name>.png``
there and returns a :class:`Drawn`: the paths and the records drawn, or ``paths=None`` and the
reason when its data is absent. Methods carry one display name and one colour everywhere
(:mod:`reports.names`). Matplotlib's object API (``Figure``) is used, so no GUI backend or
global pyplot state is involved; :func:`reports.build.build` gives each figure one scale
(:func:`reports.views.at_scale`), named in its title.
"""

from __future__ import annotations

from reports.figures.all_specs import all_specs
from reports.figures.common import Drawn, _rate_bars
from reports.figures.encoders import encoders
from reports.figures.learning_curves import learning_curves
from reports.figures.main_comparison import main_comparison, paper_ticks
from reports.figures.ode_steps import ode_steps
from reports.figures.ood import ood
from reports.figures.satisfaction_curves import satisfaction_curves
from reports.figures.scenes import scenes
from reports.figures.templates_bars import templates_bars

__all__ = ["Drawn", "_rate_bars", "all_specs", "encoders", "learning_curves", "main_comparison", "ode_steps", "ood",
           "paper_ticks", "satisfaction_curves", "scenes", "templates_bars", "FIGURES"]

FIGURES = {"main_comparison": main_comparison, "encoders": encoders, "templates_bars": templates_bars,
           "ode_steps": ode_steps, "ood": ood, "learning_curves": learning_curves,
           "satisfaction_curves": satisfaction_curves}  # the data figures; scenes reads its own files
