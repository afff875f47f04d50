"""torsion.allocator: at import, glibc's malloc keeps freed blocks (no page faults for the next
temporary); switched off by TORSION_MALLOC_TUNING=0 and by the user's own malloc settings.
Measured in fresh processes by page-fault counts (ru_minflt), which do not depend on the load."""
import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")

PROBE = r"""
import json, resource
import numpy as np
import torsion
from torsion import allocator
a = np.random.default_rng(0).standard_normal((9000, 36))       # 2.5 MiB, the batched queries' size
def modulus_like():                                             # heat_method's |∇u|²: two temporaries
    s = a * a
    s += a * a
    return s
modulus_like()                                                  # warm-up: the first touch is real
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(50):
    modulus_like()
faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0
print(json.dumps({"faults": faults, "settings": allocator.settings()}))
"""


def probe(**env):
    e = {k: v for k, v in os.environ.items() if not k.startswith(("MALLOC_", "GLIBC_TUNABLES", "TORSION_MALLOC"))}
    e.update(env)
    p = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=e, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_freed_temporaries_are_reused_without_page_faults():
    tuned, plain = probe(), probe(TORSION_MALLOC_TUNING="0")
    assert tuned["settings"]["applied"] == {"M_MMAP_THRESHOLD": 32 * 2 ** 20, "M_TRIM_THRESHOLD": 512 * 2 ** 20,
                                           "M_TOP_PAD": 16 * 2 ** 20}
    assert plain["settings"] == {"applied": {}, "why": "TORSION_MALLOC_TUNING=0"}
    pages = 9000 * 36 * 8 // 4096                                  # one temporary: 632 pages
    # glibc's defaults: the two freed blocks (2 × 632 pages) exceed the dynamic trim threshold
    # (twice the largest block freed), the heap's top goes back, and every call faults it in again
    assert plain["faults"] >= 50 * pages // 2, plain
    # tuned: the heap keeps the freed block, the next temporary reuses it
    assert tuned["faults"] < pages, tuned


def test_the_users_own_malloc_settings_are_kept():
    res = probe(MALLOC_TRIM_THRESHOLD_="1000000")
    assert res["settings"] == {"applied": {}, "why": "the user's MALLOC_TRIM_THRESHOLD_ is kept"}
