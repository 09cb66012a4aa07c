"""``python -m celproxy.io.usd_job PROXY_PICKLE OUT.usdc``: the child process of
:func:`celproxy.io.usd.usd_written_aside` (write one proxy's USD stage; one line on stderr and exit 1
if it cannot)."""

from __future__ import annotations

import pickle
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    src, out = Path(argv[0]), Path(argv[1])
    try:
        from .usd import write_proxy_usd

        with open(src, "rb") as fh:  # written by the parent process, in its own private folder
            proxy = pickle.load(fh)
        write_proxy_usd(proxy, out)
    except Exception as exc:  # noqa: BLE001 - the parent reports the reason; nothing else may escape
        print(f"{out.name}: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
