"""The `ptm` command: one verb per pipeline stage, plus previews, probes and benchmarks.

Every verb takes --params FILE, --profile NAME and repeated --set section.key=value, and --data DIR
(where artifacts land, default ./data). Stage verbs print a JSON summary and write metrics/<stage>.json.
Each family of verbs is a module of this package that lists its `Verb`s; `VERBS` is their table, and
docs/cli.md is generated from it (`python -m ptm.cli.reference`). `ptm --help` imports no torch.
"""

from __future__ import annotations

import argparse
import errno
import logging
import sys

from ptm.allocator import keep_freed_memory
from ptm.cli import benchmarks, build, evaluation, planning, probes, study, training
from ptm.cli.arguments import backend_overrides, common_parser
from ptm.cli.output import outputs_dir, stage_timing
from ptm.cli.verb import Verb
from ptm.config import load_params
from ptm.errors import PtmError
from ptm.profiling import profile_process
from ptm.progress import quiet_if
from ptm.tracking.runs import tracking_at

VERBS: tuple[Verb, ...] = (
    *planning.VERBS[:1],
    *build.VERBS,
    *training.VERBS,
    *evaluation.VERBS,
    *study.VERBS,
    *planning.VERBS[1:],
    *probes.VERBS,
    *benchmarks.VERBS,
)
UNWRITABLE = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM})  # a
# write the machine refused (no room, a read-only or foreign folder), not a bug: one line, not a traceback


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every verb."""
    common = common_parser()
    parser = argparse.ArgumentParser(prog="ptm", description=(__doc__ or "").splitlines()[0])
    verbs = parser.add_subparsers(dest="verb", required=True)
    for verb in VERBS:
        verb.add_to(verbs, common)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `ptm` console script."""
    keep_freed_memory()
    profile_process()
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    with tracking_at(args.tracking_uri):
        try:
            params = load_params(args.params, args.profile, [*args.overrides, *backend_overrides(args)])
            with stage_timing(outputs_dir(args, "metrics"), params.profile) as clock, quiet_if(args.quiet):
                clock.stage = args.run(args, params)
        except PtmError as exc:
            print(f"ptm: error: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:
            if exc.errno not in UNWRITABLE:
                raise
            print(
                f"ptm: error: cannot write {exc.filename or 'a file'}: {exc.strerror}; what was finished is kept, "
                "and a rerun resumes once there is room and permission",
                file=sys.stderr,
            )
            return 2
    return 0
