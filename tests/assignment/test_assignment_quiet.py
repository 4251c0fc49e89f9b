"""The LP path keeps stdout clean (highspy's banner would corrupt --json output)."""

import json
import subprocess
import sys


def test_lp_solve_prints_nothing_on_stdout():
    code = ("import json, numpy as np\n"
            "from optform.assignment import linear_sum_assignment\n"
            "r, c = linear_sum_assignment(np.array([[4., 1, 3], [2, 0, 5], [3, 2, 2]]),"
            " method='lp', solver='HIGHS')\n"
            "print(json.dumps(c.tolist()))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert json.loads(out) == [1, 0, 2]  # scipy's documented example optimum
