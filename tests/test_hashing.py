"""SHA-256 of the inputs: files by their bytes, rosbag2 folders by their files."""
import hashlib

from tcpest.hashing import sha256_of


def test_file_folder_and_nothing(tmp_path):
    f = tmp_path / "a.mcap"
    f.write_bytes(b"abc")
    assert sha256_of(f) == hashlib.sha256(b"abc").hexdigest()
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("x: 1\n")
    (bag / "bag_0.mcap").write_bytes(b"abc")
    h = sha256_of(bag)
    assert h is not None and len(h) == 64
    (bag / "bag_0.mcap").write_bytes(b"abd")
    assert sha256_of(bag) != h  # a changed part changes the folder's hash
    (bag / "bag_0.mcap").write_bytes(b"abc")
    assert sha256_of(bag) == h  # and only its content counts
    assert sha256_of(tmp_path / "none") is None and sha256_of("<memory>") is None
