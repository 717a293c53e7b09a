#!/usr/bin/env bash
# Builds docker/Dockerfile and runs it end to end on a machine with no
# container registry and no Docker daemon: Debian's daemonless podman/buildah
# (vfs storage, chroot isolation, host network), a debian:12 base made with
# debootstrap from the configured Debian mirror and imported under the names
# the Dockerfile asks for (debian:12, debian:12-slim), so the Dockerfile
# builds unchanged with --pull=never. Then it starts the server container on
# the shipped model, ingests the demo map with the compose ingest job's
# command (lanercnn-client maps ingest, run inside the image), waits for
# SERVING and asks for a forecast from outside the container.
#
# Usage: docker/build-local.sh [--head] [--skip-build] [--keep-running]
#   --head          build what is committed (git archive HEAD), not the working tree
#   --skip-build    run the image built last time
#   --keep-running  leave the server container running at the end
#   LANERCNN_CONTAINER_PORT  host port of the server (default 50171)
#   LANERCNN_DEBIAN_MIRROR   debootstrap mirror (default: the first URI of the apt sources)
set -euo pipefail
cd "$(dirname "$0")/.."
keep=0
head=0
build=1
for arg in "$@"; do
  case "$arg" in
    --keep-running) keep=1 ;;
    --head) head=1 ;;
    --skip-build) build=0 ;;
    *) echo "unknown option $arg" >&2; exit 2 ;;
  esac
done
sudo=""
[[ $EUID -ne 0 ]] && sudo=sudo
port="${LANERCNN_CONTAINER_PORT:-50171}"
work="$PWD/out/container"
mkdir -p "$work/data"

$sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
  podman buildah debootstrap runc >/dev/null

# Daemonless, rootful, no systemd: vfs storage, cgroupfs, file events. runc,
# not crun: crun refuses a host whose cgroups are in hybrid (v1 + v2) mode.
pm() {
  $sudo podman --storage-driver=vfs --cgroup-manager=cgroupfs --events-backend=file \
    --runtime runc "$@"
}
# Resource limits the sandbox lets a container lower but not set at the
# host's own values (setrlimit is refused at them).
limits=(--ulimit nofile=4096:4096 --ulimit nproc=4096:4096)

mirror="${LANERCNN_DEBIAN_MIRROR:-}"
if [[ -z "$mirror" ]]; then
  mirror="$(grep -hoE '^URIs: *http[^ ]+' /etc/apt/sources.list.d/*.sources 2>/dev/null | head -1 |
            sed 's/^URIs: *//')"
  mirror="${mirror:-http://deb.debian.org/debian}"
fi

if ! pm image exists docker.io/library/debian:12; then
  echo "== debian:12 base from $mirror (debootstrap, minbase)"
  rootfs="$work/rootfs"
  $sudo rm -rf "$rootfs"
  $sudo debootstrap --variant=minbase bookworm "$rootfs" "$mirror" >"$work/debootstrap.log"
  # The image's apt must find the same mirror, with the security suite.
  printf 'Types: deb\nURIs: %s\nSuites: bookworm bookworm-updates\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' \
    "$mirror" | $sudo tee "$rootfs/etc/apt/sources.list.d/debian.sources" >/dev/null
  $sudo rm -f "$rootfs/etc/apt/sources.list"
  $sudo tar -C "$rootfs" -c . | pm import - docker.io/library/debian:12 >/dev/null
  pm tag docker.io/library/debian:12 docker.io/library/debian:12-slim
  $sudo rm -rf "$rootfs"
fi

context="$PWD"
if [[ $build == 1 && $head == 1 ]]; then
  context="$work/context"
  rm -rf "$context" && mkdir -p "$context"
  git archive HEAD | tar -x -C "$context"
fi
if [[ $build == 1 ]]; then
echo "== build docker/Dockerfile from $context (podman build, chroot isolation)"
start=$(date +%s)
pm build --pull=never --isolation=chroot --network=host -f "$context/docker/Dockerfile" \
  --ignorefile "$context/docker/Dockerfile.dockerignore" \
  -t localhost/lanercnn-server:latest "$context" >"$work/build.log" 2>&1 ||
  { tail -30 "$work/build.log"; echo "image build failed; log: $work/build.log" >&2; exit 1; }
echo "built localhost/lanercnn-server in $(( $(date +%s) - start )) s"
fi
pm image ls localhost/lanercnn-server

echo "== run the server container on 127.0.0.1:$port"
pm rm -f lanercnn-local >/dev/null 2>&1 || true
$sudo rm -f "$work/data/maps.db"*
$sudo chown 10001:10001 "$work/data"
openssl rand -hex 32 >"$work/token"
chmod 644 "$work/token"
pm run -d --name lanercnn-local --network=host "${limits[@]}" \
  -v "$work/data:/data" -v "$PWD/models:/models:ro" -v "$work/token:/run/secrets/lanercnn_token:ro" \
  localhost/lanercnn-server:latest \
  --listen "127.0.0.1:$port" --store /data/maps.db \
  --weights /models/lanercnn_interaction.safetensors \
  --auth-token-file /run/secrets/lanercnn_token >/dev/null
cleanup() { [[ $keep == 1 ]] || pm rm -f lanercnn-local >/dev/null 2>&1 || true; }
trap cleanup EXIT

client() {
  pm run --rm --network=host "${limits[@]}" -v "$work/token:/run/secrets/lanercnn_token:ro" \
    --entrypoint lanercnn-client localhost/lanercnn-server:latest \
    --server "127.0.0.1:$port" --timeout 300 "$@"
}
client health --wait 120
echo "== the ingest job's command, inside the image"
client --token-file=/run/secrets/lanercnn_token maps ingest /usr/share/lanercnn/demo_intersection.osm
echo "== a forecast, from outside the container"
client predict /usr/share/lanercnn/examples/demo_intersection_scene.json
pm logs lanercnn-local 2>&1 | tail -3
