#!/usr/bin/env bash
# unpack.sh FILES_AT: puts a device call's returned runs (NAME.tgz, NAME_ckpt.tgz) under runs/, newest checkpoints
# included, and the compilation cache (jax_cache.tgz) in .jax_cache and as runs/jax_cache.tgz, so that the next call
# can carry runs/NAME and runs/jax_cache.tgz (the cache unpacked is 3x larger) and resume whether or not the machine
# stayed warm, skipping compilation on a card of the same kind. Run it in the repository's root.
set -eu
at=$1
for f in "$at"/*.tgz; do
  [ -e "$f" ] || continue
  name=$(basename "$f" .tgz)
  case $name in
    jax_cache) tar -xzf "$f" && mkdir -p runs && cp "$f" runs/jax_cache.tgz ;;  # carry runs/jax_cache.tgz
    *_ckpt) mkdir -p "runs/${name%_ckpt}"
       tar -tzf "$f" | grep -E '(^|/)checkpoints/[0-9]+/$' | while read -r d; do rm -rf "runs/${name%_ckpt}/$d"; done
       tar -xzf "$f" -C "runs/${name%_ckpt}" ;;
    *) mkdir -p runs  # a checkpoint directory is replaced, not merged (orbax leaves the old one's files unused)
       tar -tzf "$f" | grep -E '(^|/)(policy|checkpoints/[0-9]+)/$' | while read -r d; do rm -rf "runs/$d"; done
       tar -xzf "$f" -C runs ;;
  esac
  echo "unpacked $f"
done
