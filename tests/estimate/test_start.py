"""Start-up transient warning of cf/cf3: the filters start in the steady state of sample 0."""
import warnings

import numpy as np
import pytest

from synth import rigid_boom_log
from tcpest.boom import Boom
from tcpest.estimate.complementary import cf3_filters, cf_filters, run_cf, run_cf3
from tcpest.estimate.filters import START_TRANSIENT_TOL, step_peak

BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))
FS = 100.0


def _static_log(spike=0.0, duration=150.0, noise_f=0.0):
    t = np.arange(0, duration, 1 / FS)
    th = np.tile([0.6, 0.3, -0.1, -0.5], (t.size, 1))
    log = rigid_boom_log(BOOM, t, th, 0 * th, 0 * th, noise_f=noise_f, seed=3)
    log.tcp_f_zeta[0] += spike
    return log


@pytest.mark.parametrize("run, filters", [(run_cf, cf_filters), (run_cf3, cf3_filters)])
def test_spiked_first_sample_warns_and_the_predicted_peak_is_the_real_one(run, filters):
    log = _static_log(spike=3.0)
    with pytest.warns(UserWarning, match="start-up transient of up to") as rec:
        res = run(log, BOOM)
    msg = str(rec[0].message)
    assert "a_y" in msg and "--warmup" in msg
    predicted = float(msg.split("up to ")[1].split(" m")[0])
    # static boom: the error is exactly -delta times the step response of the acceleration path
    actual = np.max(np.abs(res.y_tcp - log.truth["true_y_tcp"]))
    delta = 3.0 * np.cos(-0.5)  # the spike in f_zeta seen through eq. 32 at theta_T
    assert actual == pytest.approx(delta * step_peak(filters(FS)[1], FS, 120.0), rel=1e-3)
    assert predicted == pytest.approx(actual, rel=0.02)  # the message rounds to 2 digits


@pytest.mark.parametrize("run", [run_cf, run_cf3])
def test_log_starting_at_rest_does_not_warn(run):
    log = _static_log(noise_f=0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = run(log, BOOM)
    # and its start-up error indeed stays far below the warning's tolerance
    assert np.max(np.abs(res.y_tcp - log.truth["true_y_tcp"])) < START_TRANSIENT_TOL / 5


def test_cf3_corner_above_nyquist_is_refused_through_the_cli(tmp_path, capsys):
    from tcpest_cli.main import main
    from pathlib import Path
    src = Path(__file__).resolve().parents[2] / "sample_logs" / "pose1.csv"
    params = tmp_path / "p.toml"
    params.write_text("[cf3]\nw = 1e9\n")
    code = main(["run", str(src), "--pipelines", "cf3", "--params", str(params),
                 "--out", str(tmp_path / "r"), "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "Nyquist" in err[0]
    assert not (tmp_path / "r").exists()
