#!/usr/bin/env bash
# unpack.sh FILES_AT: puts a device call's returned runs (NAME.tgz, NAME_ckpt.tgz) under runs/, newest checkpoints
# included, and the compilation cache (jax_cache.tgz) in .jax_cache and as runs/jax_cache.tgz, so that the next call
# can carry runs/NAME and runs/jax_cache.tgz (the cache unpacked is 3x larger) and resume whether or not the machine
# stayed warm, skipping compilation on a card of the same kind. Run it in the repository's root.
set -eu
at=$1
# replace_dirs ARCHIVE DEST: removes under DEST the policy/ and checkpoints/<step>/ directories ARCHIVE holds, so that
# extracting it replaces them instead of merging into them (orbax would keep the older save's files beside the new)
replace_dirs() {
  tar -tzf "$1" | grep -E '(^|/)(policy|checkpoints/[0-9]+)/$' | while read -r d; do rm -rf "$2/$d"; done
}
for f in "$at"/*.tgz; do
  [ -e "$f" ] || continue
  name=$(basename "$f" .tgz)
  case $name in
    jax_cache) tar -xzf "$f" && mkdir -p runs && cp "$f" runs/jax_cache.tgz ;;  # carry runs/jax_cache.tgz
    *_ckpt) run="runs/${name%_ckpt}"; mkdir -p "$run" && replace_dirs "$f" "$run" && tar -xzf "$f" -C "$run" ;;
    *) mkdir -p runs && replace_dirs "$f" runs && tar -xzf "$f" -C runs ;;
  esac
  echo "unpacked $f"
done
