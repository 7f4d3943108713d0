#!/usr/bin/env bash
# make test-qgis QGIS=3.40|3.44: the README's two commands, `make shade` and `make test`, in a Debian
# system that packages that QGIS (3.40: Debian 13 trixie; 3.44: unstable), made with debootstrap from
# the Debian mirror this machine's apt uses. The system lives outside the clone and is reused: the
# first run builds it, later runs only take a clean clone of HEAD (committed work only) into it.
# Run as root on Debian; ../shared is bind-mounted read-only beside the clone, as in CI.
set -euo pipefail

QGIS=${1:?usage: test_qgis.sh 3.40|3.44}
case $QGIS in
  3.40) SUITE=trixie ;;
  3.44) SUITE=sid ;;
  *) echo "QGIS=$QGIS: no Debian suite packages it here; use 3.40 (Debian 13) or 3.44 (unstable)" >&2; exit 2 ;;
esac
SOURCE=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel)
SHARED=$(realpath "$SOURCE/../shared")
CACHE=${NEURAL_HILLSHADE_CACHE:-/var/cache/neural-hillshade}
ROOT=$CACHE/chroot-$QGIS
[[ $EUID == 0 ]] || { echo "test-qgis needs root (debootstrap, chroot, mount)" >&2; exit 2; }
[[ -d $SHARED ]] || { echo "$SHARED is missing: the tests read their DEMs from ../shared" >&2; exit 2; }

host_mirror() {   # the URI of the host's own Debian suite in its apt sources (the host name is not ours to fix)
  local codename
  codename=$(. /etc/os-release && echo "$VERSION_CODENAME")
  apt-get indextargets --format '$(ORIGIN) $(CODENAME) $(REPO_URI)' |
    awk -v c="$codename" '$1 == "Debian" && $2 == c { print $3; exit }'
}

build_system() {
  local mirror started
  mirror=$(host_mirror)
  [[ -n $mirror ]] || { echo "no Debian mirror for this system in apt's sources: run apt-get update" >&2; exit 2; }
  command -v debootstrap >/dev/null || apt-get install -y -q debootstrap
  started=$SECONDS
  rm -rf "$ROOT.partial"
  mkdir -p "$CACHE"   # a new machine has no system folder yet, nor perhaps its parents
  echo "== building Debian $SUITE for QGIS $QGIS in $ROOT (once; later runs reuse it)"
  debootstrap --variant=minbase --include=make,ca-certificates,git "$SUITE" "$ROOT.partial" "$mirror" \
    > "$ROOT.debootstrap.log" 2>&1 || { tail -20 "$ROOT.debootstrap.log"; exit 1; }
  # unstable's Release file may be older than its Valid-Until stamp says it should be
  echo 'Acquire::Check-Valid-Until "false";' > "$ROOT.partial/etc/apt/apt.conf.d/99no-check-valid-until"
  mv "$ROOT.partial" "$ROOT"
  echo "== built in $((SECONDS - started)) s"
}

[[ -x $ROOT/usr/bin/make ]] || build_system

# what the host trusts (name resolution, certificate authorities), the chroot trusts: pip reaches PyPI
cp /etc/resolv.conf "$ROOT/etc/resolv.conf"
if compgen -G '/usr/local/share/ca-certificates/*' >/dev/null; then
  cp /usr/local/share/ca-certificates/* "$ROOT/usr/local/share/ca-certificates/"
fi
rm -rf "$ROOT/build/neural-hillshade" && mkdir -p "$ROOT/build/neural-hillshade" "$ROOT/build/shared"
git clone -q --no-local --no-checkout "$SOURCE" "$ROOT/build/neural-hillshade"
git -C "$ROOT/build/neural-hillshade" checkout -q --detach "$(git -C "$SOURCE" rev-parse HEAD)"
echo "== $(git -C "$SOURCE" log -1 --format='%h %s' HEAD) in Debian $SUITE"

# a private mount namespace: the mounts vanish with this process, however it ends
started=$SECONDS
unshare --mount --propagation private bash -euo pipefail -c '
  root=$1 shared=$2
  mount -t proc proc "$root/proc"
  mount --rbind /dev "$root/dev"
  mount --bind "$shared" "$root/build/shared" && mount -o remount,bind,ro "$root/build/shared"
  exec env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root LANG=C.UTF-8 QT_QPA_PLATFORM=offscreen CI="${CI:-}" \
    chroot "$root" bash -euo pipefail -c "
      update-ca-certificates >/dev/null
      # git: tests compare with earlier commits of the clone (systems built before it was included lack it)
      command -v git >/dev/null || { apt-get update -q && apt-get install -y -q --no-install-recommends git; }
      cd /build/neural-hillshade
      make shade
      echo \"== \$(qgis_process.bin --version 2>/dev/null | grep -m1 QGIS), \$(. /etc/os-release && echo \$PRETTY_NAME)\"
      make test"
' test-qgis "$ROOT" "$SHARED"
echo "== QGIS $QGIS: make shade and make test passed in $((SECONDS - started)) s"
