# protocol=strict (the default): this project's protocol. Validation formulas keep the
# generator's operand order, every score is the exact robustness of the executed rollout, and
# the data, encoders and planner are this project's own (docs/reference.md, "Protocols").
all: {}
encoder: {}
env: {}
