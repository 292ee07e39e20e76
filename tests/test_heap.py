"""peach.heap: glibc's malloc set to keep large blocks in the heap, in a fresh process."""

import os
import subprocess
import sys

CHECK = """
from peach.heap import reuse_freed_memory
print(reuse_freed_memory())
"""


def _run(env_heap: str | None) -> str:
    env = dict(os.environ)
    env.pop("PEACH_HEAP", None)
    if env_heap:
        env["PEACH_HEAP"] = env_heap
    return subprocess.run(
        [sys.executable, "-c", CHECK], capture_output=True, text=True, env=env, check=True
    ).stdout.strip()


def test_heap_setting_applies_and_can_be_declined():
    assert _run(None) == "True"  # this machine runs glibc
    assert _run("system") == "False"
