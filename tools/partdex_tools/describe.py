"""Fill the prompt templates of tools/prompts/ through an OpenAI-compatible chat endpoint.

  PARTDEX_LLM_BASE_URL=https://host/v1 PARTDEX_LLM_API_KEY=... PARTDEX_LLM_MODEL=name \
      tools/.venv/bin/python tools/describe.py mug --tasks hold liftup use --variants 3 --out mug.json
  tools/.venv/bin/python tools/describe.py mug --dry-run      # print the prompts, call nothing

Produces a JSON file in the schema of tools/descriptions/*.json (part labels from the model unless
--parts is given; ``targets`` must be filled in by hand). Not run in tests or CI: the shipped
descriptions were written for this project by hand.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import urllib.request
from pathlib import Path

from .paths import TOOLS

PROMPTS = TOOLS / "prompts"


def fill(name: str, **kw) -> str:
    return (PROMPTS / f"{name}.txt").read_text().format(**kw)


def chat(prompt: str, temperature: float) -> str:
    base = os.environ["PARTDEX_LLM_BASE_URL"].rstrip("/")
    body = json.dumps({"model": os.environ["PARTDEX_LLM_MODEL"], "temperature": temperature,
                       "messages": [{"role": "user", "content": prompt}]}).encode()
    req = urllib.request.Request(f"{base}/chat/completions", data=body, headers={
        "Content-Type": "application/json", "Authorization": f"Bearer {os.environ.get('PARTDEX_LLM_API_KEY', '')}"})
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.load(r)["choices"][0]["message"]["content"].strip()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("category")
    ap.add_argument("--tasks", nargs="+", default=["hold", "liftup", "use"])
    ap.add_argument("--parts", nargs="*", help="part labels (default: ask the model)")
    ap.add_argument("--variants", type=int, default=3)
    ap.add_argument("--temperature", type=float, default=0.9)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--dry-run", action="store_true")
    args = ap.parse_args(argv)
    cat = args.category.lower()
    if args.dry_run:
        print(fill("part_labels", category=cat))
        for t in args.tasks:
            print(fill("category", category=cat, task=t))
        for p in args.parts or ["<part>"]:
            print(fill("part", category=cat, part_label=p))
        return 0
    labels = args.parts or json.loads(chat(fill("part_labels", category=cat), 0.0))
    out = {"category": cat, "part_labels": labels, "targets": {},
           "tasks": {t: [chat(fill("category", category=cat, task=t), args.temperature) for _ in range(args.variants)]
                     for t in args.tasks},
           "parts": {p: [chat(fill("part", category=cat, part_label=p), args.temperature) for _ in range(args.variants)]
                     for p in labels}}
    text = json.dumps(out, indent=2, ensure_ascii=False) + "\n"
    if args.out:
        args.out.write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
