# protocol=paper: the reference code's protocol (mengyuest/TeLoGraF, facts in docs/reference.md,
# "Protocols"). Applied after the scale preset and the group files, before key=value overrides:
# `all` for every run, `encoder.<name>` for the selected encoder, `env.<name>` for the selected
# env. `ablate config protocol=paper` shows every key it sets.
all: {}

encoder: {}

env: {}
