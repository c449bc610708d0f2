"""The run folder's writers against today's writers (tests/reference_writers.py): estimates.csv
byte for byte, estimates.mcap message by message, estimates.parquet value by value; the
reader takes whatever was written."""
import json

import numpy as np
import pandas as pd
import pytest

from reference_writers import messages, reference_estimates_csv, reference_write_series
from tcpest.boom import load_boom
from tcpest.errors import InputError, UsageError
from tcpest.estimate.pipelines import PIPELINES
from tcpest.io import read_log
from tcpest import runfolder
from tcpest.runfolder import (estimate_columns, estimate_topics, load_run_folder, parse_outputs,
                              write_estimates_csv, write_run)
from tcpest.runner import run_pipelines
from tcpest_cli.cmd_run import default_log_path

ALL = ("csv", "mcap", "parquet")


@pytest.fixture(scope="module")
def run():
    """Every pipeline on the bundled sample log (120 s, 100 Hz, with truth)."""
    log = read_log(str(default_log_path()), None)
    return run_pipelines(log, load_boom(None), list(PIPELINES), skip_unavailable=True)


@pytest.fixture(scope="module")
def folder(run, tmp_path_factory):
    return write_run(run, tmp_path_factory.mktemp("runs") / "all", outputs=ALL)


def test_estimates_csv_is_byte_for_byte_todays_file(run, folder, tmp_path):
    assert len(run.results) == len(PIPELINES)
    reference_estimates_csv(tmp_path / "ref.csv", estimate_columns(run))
    assert (folder / "estimates.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()


def test_estimates_mcap_is_todays_messages(run, folder, tmp_path):
    reference_write_series(tmp_path / "ref.mcap", run.log.t, estimate_topics(run),
                           metadata={"source": str(run.log.meta.source),
                                     "pipelines": ",".join(run.pipelines)})
    new, ref = messages(folder / "estimates.mcap"), messages(tmp_path / "ref.mcap")
    assert len(new[0]) == (len(PIPELINES) + 1) * run.log.n_samples  # + /tcpest/truth
    assert new == ref


@pytest.mark.parametrize("block", [1, 7, 5000])
def test_csv_edge_values_and_blocks(tmp_path, block):
    """NaN (empty cell), infinities, -0, subnormal, huge, exact ties of the tenth digit,
    epoch time stamps, any block size: the bytes of pandas' writer."""
    rng = np.random.default_rng(2)
    n = 2003
    t = 1.7e9 + np.cumsum(rng.uniform(0.001, 0.02, n))
    t[:3] = [1e-5, 0.030000000000000002, 12.5]
    y = rng.normal(size=n) * 10.0 ** rng.integers(-12, 12, n)
    y[:12] = [np.nan, np.inf, -np.inf, -0.0, 0.0, 5e-324, 1e300, -1e-300, 1234567890.5,
              1234567891.5, 9.9999999995, 1e10]
    cols = {"t": t, "y_tcp_x": y, "theta1_x": np.round(y, 3), "true_y_tcp": np.full(n, np.nan)}
    write_estimates_csv(tmp_path / "new.csv", cols, block=block)
    reference_estimates_csv(tmp_path / "ref.csv", cols)
    assert (tmp_path / "new.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()


def test_csv_integer_and_boolean_columns_as_pandas_writes_them(tmp_path):
    cols = {"t": np.arange(5) / 10, "n_x": np.arange(5) * 1000, "ok_x": np.arange(5) > 2,
            "odd, name": np.arange(5.0)}
    write_estimates_csv(tmp_path / "new.csv", cols, block=2)
    reference_estimates_csv(tmp_path / "ref.csv", cols)
    assert (tmp_path / "new.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()


def test_parquet_holds_every_column_exactly(run, folder):
    pq = pytest.importorskip("pyarrow.parquet")  # the test extra installs it
    table = pq.read_table(folder / "estimates.parquet")
    cols = estimate_columns(run)
    assert table.column_names == list(cols)
    for k, v in cols.items():
        got = table.column(k).to_numpy()
        assert got.dtype == np.float64 and np.array_equal(got, v, equal_nan=True), k


def test_reader_takes_csv_then_parquet_then_mcap(run, folder, tmp_path):
    import shutil
    d = tmp_path / "copy"
    shutil.copytree(folder, d)
    from_csv = load_run_folder(d).estimates.frame
    (d / "estimates.csv").unlink()
    from_parquet = load_run_folder(d).estimates.frame
    (d / "estimates.parquet").unlink()
    from_mcap = load_run_folder(d).estimates.frame
    cols = estimate_columns(run)
    for k, v in cols.items():
        assert np.array_equal(from_parquet[k].to_numpy(), v, equal_nan=True), k
        assert np.array_equal(from_mcap[k].to_numpy(), v, equal_nan=True), k  # repr: exact
        np.testing.assert_allclose(from_csv[k].to_numpy(), v, rtol=6e-10, atol=0)  # 10 digits
    assert np.array_equal(from_csv["t"].to_numpy(), cols["t"])  # t exact


def test_run_json_lists_the_parquet_file_and_progress_names_it(run, tmp_path):
    steps = []
    out = write_run(run, tmp_path / "r", outputs=("parquet",), progress=steps.append)
    info = json.loads((out / "run.json").read_text())
    assert info["outputs"] == ["parquet"] and "estimates.parquet" in info["files"]
    assert steps == ["estimates.parquet"]
    assert sorted(p.name for p in out.iterdir()) == [".tcpest-files", "estimates.parquet",
                                                     "metrics.json", "run.json"]


def test_damaged_parquet_is_reported(run, tmp_path):
    out = write_run(run, tmp_path / "r", outputs=("parquet",))
    (out / "estimates.parquet").write_bytes(b"PAR1 not really")
    with pytest.raises(InputError, match="damaged run folder .estimates.parquet"):
        load_run_folder(out)


def test_parquet_without_pyarrow_is_a_usage_error(monkeypatch):
    monkeypatch.setattr(runfolder, "has_pyarrow", lambda: False)
    with pytest.raises(UsageError, match=r"--outputs parquet needs .* pyarrow"):
        parse_outputs("csv,parquet")
    assert parse_outputs("csv,mcap") == ("csv", "mcap")


def test_cli_writes_parquet(tmp_path):
    from tcpest_cli.main import main
    out = tmp_path / "run"
    assert main(["run", "--pipelines", "accel", "--outputs", "parquet,csv", "--out", str(out),
                 "-q"]) == 0
    est = pd.read_parquet(out / "estimates.parquet")
    assert list(est.columns[:3]) == ["t", "y_tcp_accel", "x_tcp_accel"]
    assert len(est) == json.loads((out / "run.json").read_text())["log"]["n_samples"]
