"""The worker's heap policy (sim/harness/process.py), observed through glibc's mallinfo2
in fresh processes: a freed 16 MiB block goes back to the kernel by default and stays in
the heap for reuse once ``keep_freed_memory`` ran."""

import json
import platform
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc",
                                reason="the policy is glibc's mallopt")

PROBE = """
import ctypes, json, sys
class MallInfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]
libc = ctypes.CDLL("libc.so.6")
libc.mallinfo2.restype = MallInfo2
took = None
if sys.argv[1] == "keep":
    from sim.harness.process import keep_freed_memory
    took = [keep_freed_memory(), keep_freed_memory()]
block = ctypes.create_string_buffer(16 << 20)  # malloc'd by CPython
held = libc.mallinfo2()
del block
freed = libc.mallinfo2()
print(json.dumps({"took": took, "mmapped_held": held.hblkhd, "free_in_heap": freed.fordblks}))
"""


def _probe(mode: str) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_default_glibc_hands_a_freed_block_back():
    r = _probe("default")
    assert r["mmapped_held"] >= 16 << 20  # above the default mmap threshold: its own mapping
    assert r["free_in_heap"] < 16 << 20  # unmapped on free, not kept


def test_keep_freed_memory_keeps_the_block_in_the_heap():
    r = _probe("keep")
    assert r["took"] == [True, True]  # applied once, then reported again
    assert r["mmapped_held"] < 16 << 20  # served from the heap
    assert r["free_in_heap"] >= 16 << 20  # and still there after free, for the next allocation


def test_the_config_key_is_on_by_default_and_can_be_turned_off():
    from hydra import compose, initialize_config_dir

    from sim.harness.app import CONF_DIR
    from sim.harness.schema import register_configs, to_config

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        assert to_config(compose(config_name="config")).keep_freed_memory is True
        assert to_config(compose(config_name="config", overrides=["keep_freed_memory=false"])).keep_freed_memory is False
