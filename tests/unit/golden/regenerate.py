"""Regenerate the golden CLI texts of ``tests/unit/test_review_tools.py``.

Run from the repository root: ``python tests/unit/golden/regenerate.py``; review the diff.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # the unit tests' helpers
sys.path.insert(0, str(HERE.parents[2]))  # the repository

from test_logs_review import CONFIG, write_run  # noqa: E402
from test_review_tools import DT_S  # noqa: E402

from logs.compare import compare, format_compare  # noqa: E402
from logs.review import review_log  # noqa: E402
from logs.summary import format_topic_stats  # noqa: E402


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        write_run(d / "a.mcap", duration_s=4.0, dt_s=DT_S)
        config_b = {**CONFIG, "tracker": {**CONFIG["tracker"], "kp": 1.5}}
        write_run(d / "b.mcap", duration_s=4.0, dt_s=DT_S, config=config_b, thrust_scale=1.2)
        write_run(d / "gap.mcap", duration_s=2.0, dt_s=DT_S, drop=lambda t: 1.005 < t < 1.095)
        a, b = review_log(d / "a.mcap"), review_log(d / "b.mcap")
        text = format_compare(compare(a.summary, b.summary, "a.mcap", "b.mcap")) + "\n"
        (HERE / "review_compare.txt").write_text(text, encoding="utf-8")
        stats = (
            format_topic_stats(review_log(d / "gap.mcap", display=False).summary["topic_stats"])
            + "\n"
        )
        (HERE / "review_topics_gap.txt").write_text(stats, encoding="utf-8")
    print(f"wrote {HERE / 'review_compare.txt'} and {HERE / 'review_topics_gap.txt'}")


if __name__ == "__main__":
    main()
