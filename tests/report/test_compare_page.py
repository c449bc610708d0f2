"""The compare page from plain data: the runs, the error box plot, the metrics side by side."""
from __future__ import annotations

import numpy as np
import pytest

from html_parse import decode_data_uri, parse, png_size
from tcpest.report import figures as F
from tcpest.evaluate.compare import error_groups
from tcpest.report.compare_page import boxplot_png, compare_html


def _cmp(kinds=("truth", "truth"), metrics_only=()):
    runs = ["run_a", "run_b"]
    m = {"observer.y_tcp.rmse": [0.02, 0.03], "cf.y_tcp.rmse": [0.01, None]}
    return {"runs": runs, "paths": ["/x/run_a", "/y/run_b"], "kinds": list(kinds), "metrics": m,
            "diff": {k: [None if (v is None or v0 is None) else v - v0 for v, v0 in zip(vals, [vals[0]] * 2)]
                     for k, vals in m.items()},
            "ratio": {k: [None if (v is None or v0 is None) else v / v0 for v, v0 in zip(vals, [vals[0]] * 2)]
                      for k, vals in m.items()},
            "metrics_only": list(metrics_only), "notes": [f"{r}: metrics only" for r in metrics_only]}


def _groups(seed=0):
    rng = np.random.default_rng(seed)
    return {"observer": {"run_a": rng.normal(0.0, 0.02, 500), "run_b": rng.normal(0.01, 0.03, 400)},
            "cf": {"run_a": rng.normal(-0.005, 0.01, 500)}}


def test_page_lists_runs_metrics_and_embeds_the_box_plot(tmp_path):
    cmp = _cmp()
    page = tmp_path / "c.html"
    page.write_text(compare_html(cmp, boxplot_png(_groups())))
    p = parse(page)
    assert p.sections == ["metrics", "errors", "runs"]  # no summary in this comparison
    runs_table = next(tb for tb in p.tables if tb[0][0][0] == "run")
    assert [[c[0] for c in r] for r in runs_table[1:]] == [["run_a", "/x/run_a", "truth"],
                                                            ["run_b", "/y/run_b", "truth"]]
    met = next(tb for tb in p.tables if tb[0][0][0] == "metric")
    rows = {r[0][0]: [c[0] for c in r] for r in met[1:]}
    assert rows["observer.y_tcp.rmse"][1:3] == ["0.02", "0.03"]
    assert float(rows["observer.y_tcp.rmse"][3]) == pytest.approx(0.01)  # run_b - run_a
    assert float(rows["observer.y_tcp.rmse"][4]) == pytest.approx(1.5)  # run_b / run_a
    assert rows["cf.y_tcp.rmse"][2] == "–"
    assert set(p.figures) == {"fig-compare-box"} and not p.external
    w, h = png_size(decode_data_uri(p.figures["fig-compare-box"]))
    assert w > 500 and h > 200


def test_the_given_png_is_embedded_as_is(tmp_path):
    png = boxplot_png(_groups())
    page = tmp_path / "c.html"
    page.write_text(compare_html(_cmp(), png))
    assert decode_data_uri(parse(page).figures["fig-compare-box"]) == png


@pytest.mark.parametrize("kinds,metrics_only,message", [
    (("field", "field"), (), "No run has ground truth"),
    (("truth", "truth"), ("run_a", "run_b"), "No run folder holds estimates.csv"),
])
def test_without_errors_the_page_says_why(tmp_path, kinds, metrics_only, message):
    page = tmp_path / "c.html"
    page.write_text(compare_html(_cmp(kinds, metrics_only), boxplot_png({})))
    p = parse(page)
    text = " ".join(p.text)
    assert not p.figures and text.count(message) == 1
    for r in metrics_only:
        assert f"Note: {r}: metrics only." in text
    assert boxplot_png({}) is None


def test_box_plot_panels_and_quartiles_match_numpy():
    """One panel per pipeline titled by it, one box per run whose edges are the quartiles."""
    import matplotlib.pyplot as plt
    groups = _groups(3)
    fig = F.per_pipeline_boxes(groups, "TCP height error in m", "title")
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in axes] == list(groups)
    for ax, (name, runs) in zip(axes, groups.items()):
        assert [t.get_text() for t in ax.get_xticklabels()] == list(runs)
        boxes = [pch for pch in ax.patches]
        assert len(boxes) == len(runs)
        for box, e in zip(boxes, runs.values()):
            ys = box.get_path().vertices[:, 1]
            q1, q3 = np.percentile(e, [25, 75])
            assert ys.min() == pytest.approx(q1) and ys.max() == pytest.approx(q3)
    plt.close(fig)


def _summary():
    rows = [{"pipeline": "observer", "run": "run_a", "kind": "truth", "rmse": 0.0152, "dyn_rmse": 0.009,
             "max_abs": 0.041, "best": {"rmse": True, "dyn_rmse": False, "max_abs": True}},
            {"pipeline": "observer", "run": "run_b", "kind": "truth", "rmse": 0.0201, "dyn_rmse": 0.0081,
             "max_abs": 0.05, "best": {"rmse": False, "dyn_rmse": True, "max_abs": False}},
            {"pipeline": "cf", "run": "run_f", "kind": "field", "signal_mean": 2.0, "signal_std": 0.05,
             "signal_p2p": 0.2, "best": {}}]
    return {"stats": ["rmse", "dyn_rmse", "max_abs"], "field_stats": ["signal_mean", "signal_std", "signal_p2p"],
            "units": "m", "rows": rows}


def test_the_summary_comes_first_with_the_best_values_marked(tmp_path):
    from tcpest.report.palette import pipeline_color
    cmp = _cmp()
    cmp["summary"] = _summary()
    cmp["warmup_s"] = [20.0, 15.0]
    page = tmp_path / "c.html"
    html = compare_html(cmp, boxplot_png(_groups()))
    page.write_text(html)
    p = parse(page)
    assert p.sections == ["summary", "metrics", "errors", "runs"]
    first = p.tables[0]
    assert [c[0] for c in first[0]] == ["pipeline", "run", "kind", "rmse / cm", "dyn_rmse / cm", "max_abs / cm",
                                        "signal_mean / cm", "signal_std / cm", "signal_p2p / cm"]
    cells = [[c for c in r] for r in first[1:]]
    assert [c[0] for c in cells[0]] == ["observer", "run_a", "truth", "1.52 ★", "0.90", "4.10 ★", "–", "–", "–"]
    assert ["best" in c[1].split() for c in cells[0]][3:] == [True, False, True, False, False, False]
    assert [c[0] for c in cells[1]][3:6] == ["2.01", "0.81 ★", "5.00"] and "best" in cells[1][4][1].split()
    assert [c[0] for c in cells[2]] == ["cf", "run_f", "field", "–", "–", "–", "200.00", "5.00", "20.00"]
    assert html.index('<section id="summary">') < html.index('<section id="metrics">')
    assert pipeline_color("observer") in html.split('<section id="metrics">')[0]  # swatch by name
    assert "(20 s, 15 s)" in " ".join(p.text)


def test_a_long_metric_table_is_folded_but_complete(tmp_path):
    cmp = _cmp()
    for k in range(40):
        cmp["metrics"][f"cf.theta{k}.rmse"] = [0.001 * k, 0.002 * k]
        cmp["diff"][f"cf.theta{k}.rmse"] = [0.0, 0.001 * k]
        cmp["ratio"][f"cf.theta{k}.rmse"] = [None, 2.0 if k else None]
    html = compare_html(cmp, None)
    page = tmp_path / "c.html"
    page.write_text(html)
    met = next(tb for tb in parse(page).tables if tb[0][0][0] == "metric")
    assert len(met) == 1 + len(cmp["metrics"])
    i = html.index('<section id="metrics">')
    assert html.index("<details>", i) < html.index("<table>", i)


def test_a_real_comparison_renders_with_the_errors_of_its_runs(tmp_path):
    """compare_runs + run_errors of two real run folders: the page shows both runs' boxes."""
    from report_fixtures import make_run, write_pumping_log
    from tcpest.evaluate.compare import compare_runs
    from tcpest.runfolder import load_run_folder
    log = write_pumping_log(tmp_path / "pose.csv", T=30.0, fs=25.0, seed=4)
    dirs = [make_run(log, tmp_path / n, ("accel", "observer"), warmup=10.0) for n in ("run_a", "run_b")]
    loaded = [load_run_folder(d) for d in dirs]
    cmp = compare_runs(dirs, loaded)
    groups = error_groups(cmp["runs"], loaded)
    assert set(groups) == {"accel", "observer"} and list(groups["observer"]) == ["run_a", "run_b"]
    page = tmp_path / "c.html"
    page.write_text(compare_html(cmp, boxplot_png(groups)))
    p = parse(page)
    assert p.sections == ["summary", "metrics", "errors", "runs"]
    assert set(p.figures) == {"fig-compare-box"}
    summ = p.tables[0]
    obs = [r for r in summ[1:] if r[0][0] == "observer"]
    assert [r[1][0] for r in obs] == ["run_a", "run_b"]  # the same log: equal values, both best
    assert float(obs[0][3][0].rstrip(" ★")) == pytest.approx(100 * cmp["metrics"]["observer.y_tcp.rmse"][0], abs=0.006)
    assert "(10 s, 10 s)" in " ".join(p.text)
    met = next(tb for tb in p.tables if tb[0][0][0] == "metric")
    rows = {r[0][0]: r for r in met[1:]}
    assert float(rows["observer.y_tcp.rmse"][1][0]) == pytest.approx(cmp["metrics"]["observer.y_tcp.rmse"][0], rel=1e-3)
