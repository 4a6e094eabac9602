"""``ssomotion semantics``: build label embedding tables; find the classes nearest a name.

Examples::

    ssomotion semantics table --vocab global --encoder minilm -o out/global_minilm
    ssomotion semantics table --vocab nyu40 --encoder clip --clip-weights ViT-B-32.pt -o out/nyu40_clip
    ssomotion semantics nearest "arm chair" --k 5
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np

from ssomotion.semantics.encoders import CLIP_WEIGHTS_ENV, ENCODER_NAMES, TextEncoder, get_encoder
from ssomotion.semantics.table import DEFAULT_TABLE, build_table, default_table, load_table, save_table
from ssomotion.semantics.vocab import get_vocabulary

log = logging.getLogger(__name__)

VOCAB_CHOICES = ("global", "nyu40", "mpcat40", "replica")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("semantics", help="label embedding tables", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="semantics_command", metavar="ACTION", required=True)

    table = sub.add_parser("table", help="embed every class of a vocabulary; write OUT.npy + OUT.json")
    table.add_argument("--vocab", choices=VOCAB_CHOICES, default="global", help="vocabulary (default: global)")
    table.add_argument("--encoder", choices=ENCODER_NAMES, default="minilm", help="text encoder (default: minilm)")
    _add_encoder_options(table)
    table.add_argument("-o", "--output", required=True, metavar="OUT", help="output path, without suffix")
    table.set_defaults(func=_cmd_table)

    nearest = sub.add_parser("nearest", help="print the classes whose embedding is nearest a free-text name")
    nearest.add_argument("name", metavar="NAME", help="free-text class name, e.g. 'arm chair'")
    nearest.add_argument("--k", type=int, default=5, help="how many classes to print (default: 5)")
    nearest.add_argument("--table", metavar="PATH", default=None, help=f"label table (default: shipped {DEFAULT_TABLE.name})")
    _add_encoder_options(nearest)
    nearest.set_defaults(func=_cmd_nearest)


def _add_encoder_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--clip-weights", metavar="PATH", default=None, help=f"local open_clip ViT-B-32 weights (default: ${CLIP_WEIGHTS_ENV})")
    parser.add_argument(
        "--clip-quick-gelu",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="QuickGELU activations (OpenAI weights); default: detect from the file",
    )
    parser.add_argument("--device", default="cpu", help="torch device for the encoder (default: cpu)")


def _encoder(name: str, args: argparse.Namespace) -> TextEncoder:
    kw: dict = {"device": args.device}
    if name == "clip":
        kw.update(weights=args.clip_weights, quick_gelu=args.clip_quick_gelu)
    return get_encoder(name, **kw)


def _cmd_table(args: argparse.Namespace) -> int:
    vocab = get_vocabulary(args.vocab)
    encoder = _encoder(args.encoder, args)
    t0 = time.perf_counter()
    table = build_table(vocab, encoder)
    log.info("embedded %d %s classes with %s in %.1f s", len(table), vocab.name, encoder.name, time.perf_counter() - t0)
    npy, meta = save_table(table, args.output)
    print(f"wrote {npy} ({len(table)} x {table.dim} float32) and {meta}")
    return 0


def _cmd_nearest(args: argparse.Namespace) -> int:
    table = default_table() if args.table is None else load_table(args.table)
    query = _encoder(table.encoder, args).encode([args.name])[0]
    scores = table.embeddings @ query  # rows are unit (void: zero), so this is the cosine
    valid = np.flatnonzero(np.linalg.norm(table.embeddings, axis=1) > 0)
    order = valid[np.argsort(-scores[valid], kind="stable")][: max(args.k, 0)]
    print(f"nearest {table.vocabulary} classes to {args.name!r} ({table.encoder}):")
    for rank, i in enumerate(order, 1):
        print(f"{rank:3d}. {table.names[i]:<24} id {i:<4d} cosine {scores[i]:.3f}")
    return 0
