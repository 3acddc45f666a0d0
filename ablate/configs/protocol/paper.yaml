# protocol=paper: the reference code's protocol (mengyuest/TeLoGraF, facts in docs/reference.md,
# "Protocols"). Applied after the scale preset and the group files, before key=value overrides:
# `all` for every run, `encoder.<name>` for the selected encoder, `env.<name>` for the selected
# env. `ablate config protocol=paper` shows every key it sets. The paper's score
# (satisfaction_paper: the reference's smooth robustness of the predicted states, its tau per
# env) is recorded beside ours under every protocol.
all:
  eval: {shuffle_operands: true}           # validation formulas operand-shuffled (train_gstl_v1.py:2877)
  data: {template_ratios: [1, 3, 2, 4]}    # --type_ratios 1 3 2 4
# not set here: model.attention=true (the reference's U-Net attention, :2875) needs model.net=unet,
# which scale=study replaces by the MLP; add it on the command line with a U-Net

# the reference's encoders (z_models.py; train_gstl_v1.py defaults): width 256 everywhere
encoder:
  gcn: {hidden: 256, out_dim: 256, layers: 5, last_activation: none, readout: mean}  # [8] + [256]*4 + [256] GCNConv, ReLU between, mean readout, no head
  gru: {hidden: 256, out_dim: 256, layers: 4}  # --gru_hidden_dim 256 --gru_num_layers 4
  transformer: {hidden: 256, out_dim: 256, layers: 4, heads: 2, ffn: 256}  # --emsize 256 --nhead 2 --nhid 256 --nlayers 4 (its Linear run; Dubins, mazes: 2)
  treelstm: {hidden: 256, out_dim: 256}
  treelstm_hop: {hidden: 256, out_dim: 256, layers: 4}  # --tree_hidden_dim 256 --tree_num_layers 4

# per env. The mazes time their windows from the demonstrations: no sequential_windows there.
# Rows are (controls, next states), so AntMaze's are 8 torques, then x, y.
env:
  linear: {data: {sequential_windows: reference}}
  dubins: {data: {sequential_windows: reference}}
  panda: {data: {sequential_windows: reference}}
  antmaze: {model: {channel_weights: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 1.0, 1.0]}}  # --partial_traj: xy 1.0, torques 0.05 (:1398)
