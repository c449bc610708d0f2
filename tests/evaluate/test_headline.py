"""The headline: the best causal and the best offline pipeline, each with its number."""
import math

from tcpest.evaluate.headline import Best, best_pipelines, headline_text


def test_the_best_of_each_kind_with_its_value():
    h = best_pipelines({"observer": 0.12, "cf": 0.10, "ekf": 0.0206, "ekf_rts": 0.0192,
                        "accel": None, "cf3": math.nan})
    assert h.causal == Best("ekf", 0.0206) and h.offline == Best("ekf_rts", 0.0192)
    assert h.other is None and h.best == h.offline
    assert headline_text(h, window="after the 20 s warm-up") == (
        "best causal: ekf, TCP height rmse 2.06 cm after the 20 s warm-up; "
        "best offline: ekf_rts 1.92 cm")


def test_an_offline_pipeline_no_better_than_the_causal_one_says_so():
    h = best_pipelines({"ekf": 0.0218, "ekf_rts": 0.0224, "observer": 0.12})
    assert h.best == Best("ekf", 0.0218)
    assert headline_text(h) == ("best causal: ekf, TCP height rmse 2.18 cm; best offline: "
                                "ekf_rts 2.24 cm, no better than ekf here")


def test_a_missing_kind_is_named():
    only_causal = headline_text(best_pipelines({"observer": 0.015, "accel": 0.11}))
    assert only_causal == ("best causal: observer, TCP height rmse 1.50 cm; no offline "
                           "pipeline (ekf_rts) in this run")
    only_offline = headline_text(best_pipelines({"ekf_rts": 0.004}))
    assert only_offline == "best offline: ekf_rts, TCP height rmse 0.40 cm; no causal pipeline in this run"
    assert "no best pipeline" in headline_text(best_pipelines({"ekf": None}))


def test_a_name_outside_the_registry_is_never_passed_over_silently():
    h = best_pipelines({"observer": 0.02, "ekf_rts": 0.01, "old_smoother": 0.005})
    assert h.other == Best("old_smoother", 0.005) and h.best is h.other
    text = headline_text(h)
    assert text.startswith("best causal: observer") and "lower still: old_smoother 0.50 cm" in text
    # not named when it is not the best
    assert "old_" not in headline_text(best_pipelines({"observer": 0.02, "old_smoother": 0.5}))


def test_ties_go_to_the_first_name_and_values_can_be_worded():
    h = best_pipelines({"cf": 0.05, "cf3": 0.05})
    assert h.causal.name == "cf"
    assert headline_text(h, criterion="median rmse", value=lambda v: f"{v:.3f} m") == (
        "best causal: cf, median rmse 0.050 m; no offline pipeline (ekf_rts) in this run")
