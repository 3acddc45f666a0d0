# protocol=paper: the reference code's protocol (mengyuest/TeLoGraF, facts in docs/reference.md,
# "Protocols"). Applied after the scale preset and the group files, before key=value overrides:
# `all` for every run, `encoder.<name>` for the selected encoder, `env.<name>` for the selected
# env. `ablate config protocol=paper` shows every key it sets. The paper's score
# (satisfaction_paper: the reference's smooth robustness of the predicted states, its tau per
# env) is recorded beside ours under every protocol.
all:
  eval: {shuffle_operands: true}           # validation formulas operand-shuffled (train_gstl_v1.py:2877)
  data: {template_ratios: [1, 3, 2, 4]}    # --type_ratios 1 3 2 4

encoder: {}

env:  # the mazes time their windows from the demonstrations: no sequential_windows there
  linear: {data: {sequential_windows: reference}}
  dubins: {data: {sequential_windows: reference}}
  panda: {data: {sequential_windows: reference}}
