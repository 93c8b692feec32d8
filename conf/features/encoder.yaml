# Fluid features u = the pretrained autoencoder's latent of fluid_velocity (paper section 3),
# via fsc_torchrl.features.make_features(kind="encoder", env_name, quality, ...).
kind: encoder
checkpoint: null     # null: the pretrained encoder of the env's task family at env.quality (load_encoder)
scale: 0.1           # factor on the latent (the reference uses 0.1 / 1 / 0.5 per task)
concat: true         # append to `observation` (s = (d q u)); false: only `fluid_features`
drop_field: false    # true: remove fluid_velocity from the env's output (replay memory)
