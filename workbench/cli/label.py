"""``workbench label``: summarise or export a labelling session from the shell.

Labelling itself happens in the notebook app (:class:`labelling.Labeler`); these
commands read its session file (COCO JSON) without the widgets::

    workbench label info frames/labels.json
    workbench label export frames/labels.json --out train/ [--source frames/]
    workbench train-detector --data coco:train/annotations.json

The session file remembers where its frames came from (``source_spec``); give
``--source`` when they moved or were in memory. ``labelling`` is imported only
when the command runs, so ``workbench`` itself never imports it.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

from workbench.errors import WorkbenchError
from workbench.fileio import read_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "label", help="summarise or export a labelling session (labels made in the notebook app)",
        description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="label_command", metavar="ACTION")
    sub.required = True
    info = sub.add_parser("info", help="frames, labelled frames and boxes per class")
    info.add_argument("session", help="the session's COCO JSON file")
    info.set_defaults(func=run)
    ex = sub.add_parser("export", help="write training data (annotations.json + images/)")
    ex.add_argument("session", help="the session's COCO JSON file")
    ex.add_argument("--out", required=True, help="output folder")
    ex.add_argument("--source", default=None,
                    help="image folder, video or data set spec (default: the one stored)")
    ex.add_argument("--include-propagated", action="store_true",
                    help="also export propagated boxes nobody accepted yet")
    ex.add_argument("--all-frames", action="store_true",
                    help="export every frame, not only the labelled ones")
    ex.set_defaults(func=run)


def _source_of(session_path: str, given: str | None) -> str:
    if given:
        return given
    meta = read_json(session_path).get("workbench_session") or {}
    spec = meta.get("source_spec")
    if not spec:
        raise WorkbenchError("the session file does not say where its frames are (they were "
                             "in memory); give --source FOLDER, VIDEO or SPEC",
                             path=session_path)
    return str(spec)


def run(args: argparse.Namespace) -> int:
    from labelling.session import LabelSession

    if args.label_command == "info":
        doc = read_json(args.session)
        if not isinstance(doc, dict) or "images" not in doc:
            raise WorkbenchError("not a COCO session file (no 'images')", path=args.session)
        cats = {c["id"]: c["name"] for c in doc.get("categories") or []}
        anns = doc.get("annotations") or []
        meta = doc.get("workbench_session") or {}
        per_class = Counter(cats.get(a.get("category_id"), "?") for a in anns)
        n_prop = sum(1 for a in anns if a.get("propagated"))
        with_boxes = len({a.get("image_id") for a in anns})
        with_layout = sum(1 for im in doc["images"] if im.get("layout"))
        print(f"session {args.session}")
        print(f"  source: {meta.get('source', '?')}")
        print(f"  frames: {len(doc['images'])} (with boxes {with_boxes}, with a layout "
              f"{with_layout}); last frame {meta.get('last_frame', 0)}")
        print(f"  boxes: {len(anns)} ({n_prop} propagated, not accepted)")
        for name in meta.get("classes") or sorted(per_class):
            print(f"    {name}: {per_class.get(name, 0)}")
        skipped = meta.get("skipped") or []
        if skipped:
            print(f"  skipped files: {len(skipped)}")
        return 0
    if not Path(args.session).is_file():
        raise WorkbenchError("session file not found", path=args.session)
    source = _source_of(args.session, args.source)
    with LabelSession(args.session, source) as s:
        out = s.export(args.out, include_propagated=args.include_propagated,
                       only_labelled=not args.all_frames)
    print(f"wrote {out}; train with: workbench train-detector --data coco:{out}")
    return 0
