import pytest

from tcpest.errors import ConfigError
from tcpest.tomlfile import read_toml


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
