"""Learning check through the training package (slow): Pendulum-v1 with the cpu/pendulum preset
(4000 frames, 1000 random, one update per frame, 64x64 MLPs, K = 10). The method's losses in a
plain TorchRL script: test_sd3_dropin.py (SD3Loss learns there too) and notebook 04 (every loss).

Measured through recipes/train.py on the 2-core machine (seed 0, 5 evaluation episodes):
two_step_sd3 -384, sd3 -326, td3 -952 (random about -1170); about a minute for two_step_sd3, the one
trained here.
"""

import pytest

from fsc_torchrl.training import compose_config, train

TWO_STEP_MIN_RETURN = -800.0  # with margin below the measured -384; random is about -1200


@pytest.mark.slow
def test_two_step_sd3_learns_pendulum_through_the_trainer(tmp_path):
    # sd3 (-326 through the trainer) learns in test_sd3_dropin.py; td3 (-952) is TorchRL's loss
    cfg = compose_config(["experiment=cpu/pendulum", "algo=two_step_sd3", f"run_dir={tmp_path / 'two_step_sd3'}",
                          "progress_bar=false", "plot=false"])
    summary = train(cfg)
    assert summary["frames"] == 4000 and summary["updates"] == 3000
    print("Pendulum-v1 after 4000 frames: two_step_sd3", round(summary["final_eval_return"]))
    assert summary["final_eval_return"] > TWO_STEP_MIN_RETURN, summary["final_eval_return"]
