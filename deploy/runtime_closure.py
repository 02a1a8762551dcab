#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Writes the runtime root filesystem of the container image: the binaries and exactly the shared
libraries they load, nothing else.

    python3 deploy/runtime_closure.py ROOTFS BINARY...

ROOTFS receives
  usr/local/bin/BINARY                         each binary;
  usr/local/lib/bwthumb/SONAME                 every library `ldd` resolves for the binaries (the
                                               transitive closure), under its soname, except those of
                                               the packages every Debian base image has (BASE_PACKAGES);
  etc/ld.so.conf.d/bwthumb.conf                the loader path (the Dockerfile runs ldconfig);
  usr/share/doc/PACKAGE/copyright              the licence of each package a library comes from;
  usr/share/doc/bwthumb/runtime-libraries.tsv  soname, file, package, version, bytes: what to rebuild
                                               the image for when Debian publishes a security update.

Why not apt in the runtime stage (deploy/Dockerfile, docs/deploy.md): libopencv-core406 depends on
libglx0, which depends on libglx-mesa0, which pulls Mesa's DRI drivers and LLVM 15 (~200 MB) that a
process without a GL context never loads. Copying the closure keeps the image to what the binaries
map. Exit status: 0, or 1 with one line on stderr (an unresolved library, a library no package owns).
"""
import os
import pathlib
import re
import shutil
import subprocess
import sys

# Packages in every Debian base image (debian:12 and debian:12-slim) whose libraries the binaries
# load; the image uses the base's copies so that libc and the loader stay one consistent set.
BASE_PACKAGES = {"libc6", "libgcc-s1", "libstdc++6"}
LIB_DIR = "usr/local/lib/bwthumb"


def ldd(binary):
    """({soname: resolved path}, interpreter path or None) of `ldd binary`; raises on a library
    the loader cannot resolve."""
    r = subprocess.run(["ldd", str(binary)], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"ldd {binary} failed: {r.stderr.strip() or r.stdout.strip()}")
    libs, missing, interp = {}, [], None
    for line in r.stdout.splitlines():
        m = re.match(r"\s*(\S+)\s+=>\s+(\S+)\s+\(", line)
        if m:
            libs[m.group(1)] = m.group(2)
        elif "not found" in line:
            missing.append(line.strip())
        else:
            m = re.match(r"\s*(/\S+)\s+\(", line)
            if m:
                interp = m.group(1)
    if missing:
        raise RuntimeError(f"ldd {binary}: unresolved: {'; '.join(missing)}")
    return libs, interp


def _spellings(path):
    # Debian 12 is /usr-merged: dpkg records whichever of /lib/... or /usr/lib/... a package ships.
    out = []
    for p in (path, os.path.realpath(path)):
        out += [p, p[4:] if p.startswith("/usr/") else "/usr" + p]
    return list(dict.fromkeys(out))


def owning_packages(paths):
    """{path: Debian package shipping it, or None}, from one `dpkg -S` run."""
    spellings = {p: _spellings(p) for p in paths}
    every = sorted({s for ss in spellings.values() for s in ss})
    r = subprocess.run(["dpkg", "-S"] + every, capture_output=True, text=True)
    owner = {}
    for line in r.stdout.splitlines():
        if line.startswith("diversion") or ": " not in line:
            continue
        pkgs, _, file = line.partition(": ")
        owner.setdefault(file.strip(), pkgs.split(",")[0].split(":")[0].strip())
    return {p: next((owner[s] for s in ss if s in owner), None) for p, ss in spellings.items()}


def system_libraries():
    """{soname: path} of the loader's cache (`ldconfig -p`), the x86-64 entries."""
    r = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True)
    out = {}
    for line in r.stdout.splitlines():
        m = re.match(r"\s*(\S+)\s+\(([^)]*)\)\s+=>\s+(\S+)", line)
        if m and "x86-64" in m.group(2):
            out.setdefault(m.group(1), m.group(3))
    return out


def dlopened(binary, system):
    """Sonames the binary names in its own bytes that the loader's cache knows and ldd does not
    list: the libraries it loads with dlopen on first use (lib3mf, D-format-8). A soname merely
    mentioned in a message is copied too, which costs bytes, never a failure."""
    data = pathlib.Path(binary).read_bytes()
    names = {m.decode() for m in re.findall(rb"(?<![A-Za-z0-9_.+-])(lib[A-Za-z0-9_+-]+\.so(?:\.[0-9]+)+)\x00", data)}
    return {n: system[n] for n in sorted(names) if n in system}


def closure(binaries):
    """[(soname, path, package)] of every library the binaries load (linked, or named for dlopen
    with their own dependencies), base packages included."""
    libs = {}
    system = system_libraries()
    for b in binaries:
        linked = ldd(b)[0]
        libs.update(linked)
        for so, path in dlopened(b, system).items():
            if so not in linked:
                libs[so] = path
                libs.update(ldd(path)[0])
    owner = owning_packages(sorted(set(libs.values())))
    out = []
    for so, path in sorted(libs.items()):
        if owner[path] is None:
            raise RuntimeError(f"{so} ({path}) belongs to no Debian package")
        out.append((so, path, owner[path]))
    return out


def package_version(pkg):
    r = subprocess.run(["dpkg-query", "-W", "-f=${Version}", pkg], capture_output=True, text=True)
    return r.stdout.strip() or "?"


def write_rootfs(rootfs, binaries):
    """Writes ROOTFS (see the module docstring); returns (libraries, packages, bytes) copied."""
    rootfs = pathlib.Path(rootfs)
    libs = [(so, path, pkg) for so, path, pkg in closure(binaries) if pkg not in BASE_PACKAGES]
    bin_dir, lib_dir = rootfs / "usr/local/bin", rootfs / LIB_DIR
    bin_dir.mkdir(parents=True, exist_ok=True)
    lib_dir.mkdir(parents=True, exist_ok=True)
    total = 0
    for b in binaries:
        shutil.copy2(b, bin_dir / pathlib.Path(b).name)
        total += pathlib.Path(b).stat().st_size
    rows = []
    for so, path, pkg in libs:
        real = os.path.realpath(path)
        dest = lib_dir / so
        shutil.copyfile(real, dest)
        dest.chmod(0o644)
        size = dest.stat().st_size
        total += size
        rows.append(f"{so}\t{real}\t{pkg}\t{package_version(pkg)}\t{size}")
    conf = rootfs / "etc/ld.so.conf.d"
    conf.mkdir(parents=True, exist_ok=True)
    (conf / "bwthumb.conf").write_text(f"/{LIB_DIR}\n", encoding="utf-8")
    packages = sorted({pkg for _, _, pkg in libs})
    for pkg in packages:
        src = pathlib.Path("/usr/share/doc") / pkg / "copyright"
        if src.exists():
            (rootfs / "usr/share/doc" / pkg).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, rootfs / "usr/share/doc" / pkg / "copyright")
    doc = rootfs / "usr/share/doc/bwthumb"
    doc.mkdir(parents=True, exist_ok=True)
    (doc / "runtime-libraries.tsv").write_text(
        "soname\tfile\tpackage\tversion\tbytes\n" + "\n".join(rows) + "\n", encoding="utf-8")
    return len(libs), len(packages), total


def main(argv):
    if len(argv) < 3:
        print("usage: runtime_closure.py ROOTFS BINARY...", file=sys.stderr)
        return 2
    try:
        n_libs, n_pkgs, total = write_rootfs(argv[1], argv[2:])
    except (RuntimeError, OSError) as e:
        print(f"runtime_closure: {e}", file=sys.stderr)
        return 1
    print(f"runtime_closure: {len(argv) - 2} binaries, {n_libs} libraries from {n_pkgs} packages, "
          f"{total / 1e6:.1f} MB into {argv[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
