#!/usr/bin/env bash
# unpack.sh FILES_AT: puts a device call's returned runs (NAME.tgz, NAME_ckpt.tgz) under runs/, newest checkpoints
# included, so that the next call can carry runs/NAME and resume whether or not the machine stayed warm.
set -eu
at=$1
for f in "$at"/*.tgz; do
  [ -e "$f" ] || continue
  name=$(basename "$f" .tgz)
  case $name in
    *_ckpt) mkdir -p "runs/${name%_ckpt}" && tar -xzf "$f" -C "runs/${name%_ckpt}" ;;
    *) mkdir -p runs && tar -xzf "$f" -C runs ;;
  esac
  echo "unpacked $f"
done
