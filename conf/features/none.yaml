# No fluid features: the state is (d q) only (the encoder ablation).
kind: none
