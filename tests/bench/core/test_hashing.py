"""One canonical-JSON hasher serves job keys, manifest hashes and the simulator fingerprint."""

import hashlib
import json

from grasp_bench.bench.data.manifest import manifest_hash
from grasp_bench.bench.core.hashing import canonical_json, file_sha256, sha256_json
from grasp_bench.bench.runner.store import job_key
from grasp_bench.sim.config import SimConfig


def test_canonical_json_is_order_and_whitespace_free():
    assert canonical_json({"b": [1, 2], "a": "é"}) == '{"a":"\\u00e9","b":[1,2]}'
    assert sha256_json({"b": 1, "a": 2}) == sha256_json({"a": 2, "b": 1})


def test_every_hash_is_the_one_hasher_and_unchanged_from_before():
    data = {"z": 1, "a": [1.5, "x"], "n": None}
    before = hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    assert sha256_json(data) == job_key(data) == manifest_hash(data) == before
    config = SimConfig()
    text = json.dumps(config.to_dict(), sort_keys=True, separators=(",", ":"))
    assert config.fingerprint() == hashlib.sha256(text.encode()).hexdigest() == sha256_json(config.to_dict())


def test_a_file_is_hashed_whole_across_its_read_blocks(tmp_path):
    data = bytes(range(256)) * (5 * 4096 + 7)  # 5 MiB and a bit: several 1 MiB blocks and a tail
    (tmp_path / "f").write_bytes(data)
    assert file_sha256(tmp_path / "f") == hashlib.sha256(data).hexdigest()
    (tmp_path / "empty").write_bytes(b"")
    assert file_sha256(str(tmp_path / "empty")) == hashlib.sha256(b"").hexdigest()
