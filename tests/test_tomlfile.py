import math
import warnings
from dataclasses import dataclass
import pytest

from tcpest.errors import ConfigError
from tcpest.tomlfile import read_table, read_toml, setting, table_fields


def test_missing_and_invalid_files_are_one_line_config_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"nope.toml: boom file not found; pass an existing TOML file with --boom"):
        read_toml(tmp_path / "nope.toml", "boom", "--boom")
    bad = tmp_path / "bad.toml"
    bad.write_text("[boom\nx = 1")
    with pytest.raises(ConfigError, match="not a valid TOML thresholds file") as exc:
        read_toml(bad, "thresholds")
    assert "\n" not in str(exc.value)
    good = tmp_path / "g.toml"
    good.write_text("[a]\nb = 2\n")
    assert read_toml(good, "params") == {"a": {"b": 2}}


@pytest.mark.parametrize("kind, option", [("params", "--params"), ("thresholds", "--thresholds"),
                                          ("tolerances", "--tolerances")])
def test_a_folder_is_not_a_toml_file(tmp_path, kind, option):
    with pytest.raises(ConfigError, match=rf"is a directory, not a {kind} file; pass a TOML file "
                                          rf"with {option}"):
        read_toml(tmp_path, kind, option)






@dataclass(frozen=True)
class Sub:
    a: float = setting(1.0, ge=0)


@dataclass(frozen=True)
class T:
    lengths: tuple = setting(kind=float, shape="list", gt=0, length="n", plausible=1000, unit="m")
    gain: float | tuple = setting(-5e-3, shape="either")
    order: int = setting(2, kind=int, ge=1, le=8)
    kind: str = setting("butter", kind=str, choices=("butter", "bessel"))
    flag: bool = setting(False, kind=bool)
    sub: Sub = setting(Sub, kind=Sub)
    window: tuple | str = setting("auto", parse=lambda v: v if v == "auto" else _pair(v))


def _pair(v):
    if isinstance(v, list) and len(v) == 2 and v[1] > v[0]:
        return (float(v[0]), float(v[1]))
    raise ValueError('must be "auto" or [t0, t1] with t1 > t0')


CTX = {"n": 2, "n_what": "segment_lengths"}


def read(d, **kw):
    return read_table(T, d, source="f.toml", table="t", context=CTX, **kw)


def test_values_are_converted_and_defaults_kept():
    t = read({"lengths": [1, 2.5], "gain": [1, 2], "order": 3.0, "sub": {"a": 2}})
    assert t.lengths == (1.0, 2.5) and t.gain == (1.0, 2.0) and t.order == 3 and isinstance(t.order, int)
    assert t.kind == "butter" and t.flag is False and t.sub == Sub(2.0) and t.window == "auto"
    assert read({"lengths": [1, 2], "gain": 4}).gain == 4.0


@pytest.mark.parametrize("data,msg", [
    ({}, "missing key [t].lengths; add it: a list of numbers in m"),
    ({"lengths": [1, math.nan]}, "[t].lengths must be finite, got [1, nan]; give a finite number"),
    ({"lengths": [1, -1]}, "[t].lengths must be positive, got [1, -1]; give values > 0 m"),
    ({"lengths": [1, 1e9]}, "[t].lengths = [1, 1000000000.0] is implausible (|value| at most "
                            "1000 m); check the units and the value"),
    ({"lengths": [1]}, "[t].lengths has 1 entries but segment_lengths has 2; give 2 values"),
    ({"lengths": "1"}, "[t].lengths must be a list of numbers, got '1'; write a list such as "
                       "[9.0, 8.0] (numbers, no quotes)"),
    ({"lengths": [1, True]}, "[t].lengths must be a list of numbers, got [1, True]; write a list "
                             "such as [9.0, 8.0] (numbers, no quotes)"),
    ({"lengths": [1, 2], "gain": True}, "[t].gain must be a number or a list of numbers, got "
     "True; write a number such as 0.5 or a list such as [0.5, 0.4] (no quotes)"),
    ({"lengths": [1, 2], "order": 9}, "[t].order must be <= 8, got 9; give a value <= 8"),
    ({"lengths": [1, 2], "order": 2.5}, "[t].order must be an integer, got 2.5; give a whole number"),
    ({"lengths": [1, 2], "order": "3"}, "[t].order must be an integer, got '3'; write a whole "
                                        "number such as 3 (no quotes)"),
    ({"lengths": [1, 2], "kind": "cheby"}, "[t].kind = 'cheby'; choose one of butter, bessel"),
    ({"lengths": [1, 2], "flag": 1}, "[t].flag must be true or false, got 1; write true or false "
                                     "(no quotes)"),
    ({"lengths": [1, 2], "sub": {"a": -1}}, "[t.sub].a must not be negative, got -1; give a "
                                            "value >= 0"),
    ({"lengths": [1, 2], "sub": 3}, "[t.sub] must be a table; write it as a [t.sub] section of "
                                    "key = value lines"),
    ({"lengths": [1, 2], "window": [3, 1]}, '[t].window must be "auto" or [t0, t1] with t1 > t0, '
                                            'got [3, 1]; give "auto" or [t0, t1] with t1 > t0'),
    ({"lengths": [1, 2], "bogus": 1}, "unknown key(s) bogus in [t]; known keys: lengths, gain, "
                                      "order, kind, flag, sub, window; correct or remove it"),
])
def test_one_line_errors_say_what_to_do(data, msg):
    """Every message is one line: <file>: <problem>; <what to do>."""
    with pytest.raises(ConfigError) as exc:
        read(data)
    assert str(exc.value) == f"f.toml: {msg}"


def test_unknown_keys_can_warn_instead():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        t = read({"lengths": [1, 2], "bogus": 1}, unknown="warn")
    assert t.lengths == (1.0, 2.0)
    assert any("unknown key(s) in [t]: bogus (ignored" in str(r.message) for r in rec)


def test_label_names_keys_of_array_tables():
    with pytest.raises(ConfigError, match=r"^f\.toml: \[\[imu\]\] seg1: order must be"):
        read_table(T, {"lengths": [1, 2], "order": 0}, source="f.toml", table="imu",
                   label="[[imu]] seg1: {key}", context=CTX)


def test_not_a_table():
    with pytest.raises(ConfigError, match=r"\[t\] must be a table"):
        read_table(T, 3, source="f.toml", table="t")


def test_table_fields_lists_declarations():
    names = [n for n, _, _ in table_fields(T)]
    assert names == ["lengths", "gain", "order", "kind", "flag", "sub", "window"]
    spec = dict((n, s) for n, _, s in table_fields(T))
    assert spec["order"].le == 8 and spec["lengths"].unit == "m"


# -- the writer: toml_text reads back to the same values (tomllib is the oracle) ------------------

def test_toml_text_round_trips_a_nested_document():
    import tomllib

    import numpy as np

    from tcpest.tomlfile import toml_text
    data = {"title": "Betonpumpe Größe 1 \"M\" \\ tab\tdel\x7fend", "n": np.int64(3),
            "ok": True, "x": np.float64(0.1), "tiny": 1e-300, "neg": -2.5,
            "list": [1.0, 2.0, 3.5], "arr": np.array([0.25, -0.5]), "skip": None,
            "boom": {"base_height": 4.0, "segment_lengths": (9.0, 8.0),
                     "sub": {"deep": "x", "a key.with dots": 1}},
            "imu": [{"role": "seg1", "axes": ["+x", "-z"]}, {"role": "tcp"}]}
    text = toml_text(data)
    back = tomllib.loads(text)
    want = {k: v for k, v in data.items() if k != "skip"}
    want = {**want, "n": 3, "x": 0.1, "arr": [0.25, -0.5],
            "boom": {"base_height": 4.0, "segment_lengths": [9.0, 8.0],
                     "sub": {"deep": "x", "a key.with dots": 1}}}
    assert back == want
    assert "Größe" in text  # UTF-8 as it is, not escaped
    assert "[boom.sub]" in text and text.count("[[imu]]") == 2


def test_toml_text_writes_comments_and_refuses_what_toml_cannot_hold():
    import math
    import tomllib

    from tcpest.tomlfile import toml_text, toml_value
    text = toml_text({"observer": {"k_theta": -0.002, "k_b": 1e-4}, "cf": {"w_cf": 0.5}},
                     {("observer", "k_b"): "tuned; start 0.0001"})
    assert "k_b = 0.0001  # tuned; start 0.0001\n" in text
    assert tomllib.loads(text) == {"observer": {"k_theta": -0.002, "k_b": 1e-4},
                                   "cf": {"w_cf": 0.5}}
    assert text.startswith("[observer]\n")
    for bad in (math.nan, math.inf, [1.0, -math.inf]):
        with pytest.raises(ValueError, match="not finite"):
            toml_value(bad)
    with pytest.raises(TypeError, match="no TOML form for object"):
        toml_value(object())
