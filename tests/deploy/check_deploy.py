#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Static checks of the deployment files that cannot be run here (no Docker, no systemd as PID 1).

    python3 tests/deploy/check_deploy.py --repo . --server build/bin/bwthumb-server
    python3 tests/deploy/check_deploy.py --repo . --server build/bin/bwthumb-server --print-runtime-packages

deploy/Dockerfile:
  * every stage is FROM debian:12 (bookworm); the build stage installs exactly the BUILD_PACKAGES
    of scripts/install-deps.sh; every package named exists in Debian 12 (`apt-cache show`);
  * every COPY source exists in the repository and is let through by deploy/Dockerfile.dockerignore;
  * the runtime stage installs no packages: it copies the root filesystem deploy/runtime_closure.py
    writes in the build stage (the binaries and the shared libraries `ldd` resolves for them, each
    from a Debian package, minus the base image's libc6, libgcc-s1, libstdc++6) and runs ldconfig;
  * that root filesystem, written here from the built binaries and completed with only the base
    packages' libraries and the loader, runs the CLI (a cube to PNG) and the server (/healthz)
    under chroot (when run as root; skipped with a message otherwise);
  * config copied to /etc/bwthumb/bwthumb.json, BWTHUMB_HOST=0.0.0.0, ENV keys are server options,
    EXPOSE = port, non-root USER, HEALTHCHECK on /healthz using only installed tools, STOPSIGNAL SIGTERM.
deploy/systemd: stop timeout > deadline_ms + drain_ms, SIGTERM, restart, hardening, env-file keys.
deploy/nginx/bwthumb.conf: body size = max_body_bytes, timeouts >= deadline/body timeout, retries
  (POST included, 503 not: it would mark instances down), limit_conn with its own 503 + Retry-After,
  request buffering, upstream keep-alive.
Exit 0 when all pass, 1 on a failure, 77 (CTest skip) when the host has no dpkg/apt/ldd.
"""
import argparse
import os
import pathlib
import re
import shlex
import shutil
import subprocess
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import deploylib  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "deploy"))
import runtime_closure  # noqa: E402

# Binaries Debian marks Essential (always present): a HEALTHCHECK may use these without installing.
ESSENTIAL_TOOLS = {"bash", "sh", "test", "true", "cat", "grep", "sed", "timeout", "sleep"}
# Tools that come from a non-essential package.
TOOL_PACKAGES = {"curl": "curl", "wget": "wget", "nc": "netcat-openbsd", "python3": "python3"}


# ---------------------------------------------------------------------------------------------
# Dockerfile parsing

def dockerfile_instructions(text):
    """[(INSTRUCTION, argument text)] with continuations joined and comments dropped."""
    out, cur = [], ""
    for raw in text.splitlines():
        line = raw.strip()
        if not cur and (not line or line.startswith("#")):
            continue
        if cur and line.startswith("#"):  # comment lines inside a continued instruction
            continue
        if line.endswith("\\"):
            cur += line[:-1] + " "
            continue
        cur += line
        op, _, rest = cur.strip().partition(" ")
        out.append((op.upper(), rest.strip()))
        cur = ""
    if cur.strip():
        op, _, rest = cur.strip().partition(" ")
        out.append((op.upper(), rest.strip()))
    return out


def dockerfile_stages(text):
    stages = []
    for op, rest in dockerfile_instructions(text):
        if op == "FROM":
            words = rest.split()
            flags = [w for w in words if w.startswith("--")]
            words = [w for w in words if not w.startswith("--")]
            name = words[2] if len(words) >= 3 and words[1].lower() == "as" else None
            stages.append({"base": words[0], "name": name, "flags": flags, "ins": []})
        elif stages:
            stages[-1]["ins"].append((op, rest))
    return stages


def apt_installs(run_text):
    """Package names of every `apt-get install` in a RUN command."""
    pkgs = []
    for segment in re.split(r"&&|\|\||;", run_text):
        words = shlex.split(segment)
        for tool in ("apt-get", "apt"):
            if tool in words:
                rest = words[words.index(tool) + 1:]
                if "install" in rest:
                    rest = rest[rest.index("install") + 1:]
                    pkgs += [w for w in rest if not w.startswith("-") and "=" not in w]
    return pkgs


def copy_args(rest):
    """(flags, sources, dest) of a COPY/ADD, exec (JSON) or shell form."""
    rest = rest.strip()
    if rest.startswith("["):
        import json
        words = json.loads(rest)
    else:
        words = shlex.split(rest)
    flags = [w for w in words if w.startswith("--")]
    words = [w for w in words if not w.startswith("--")]
    return flags, words[:-1], words[-1]


def build_packages(repo):
    text = (repo / "scripts" / "install-deps.sh").read_text(encoding="utf-8")
    m = re.search(r"^BUILD_PACKAGES=\((.*?)^\)", text, re.S | re.M)
    if not m:
        raise SystemExit("no BUILD_PACKAGES=( ... ) array in scripts/install-deps.sh")
    body = "\n".join(line.split("#", 1)[0] for line in m.group(1).splitlines())
    return body.split()


def dockerignore_allows(ignore_lines, path):
    """A small subset of .dockerignore semantics: last matching pattern wins; `**`/`*` match all."""
    allowed = True
    for pat in ignore_lines:
        neg = pat.startswith("!")
        p = pat[1:] if neg else pat
        p = p.strip("/")
        hit = p in ("**", "*") or path == p or path.startswith(p + "/")
        if hit:
            allowed = neg
    return allowed


# ---------------------------------------------------------------------------------------------
# Packages and libraries

def apt_missing(names):
    """Names `apt-cache show` does not know (one apt-cache run; a name it prints a record for
    exists, purely virtual names print none)."""
    r = subprocess.run(["apt-cache", "show", "--no-all-versions"] + list(names), capture_output=True, text=True)
    found = set(re.findall(r"^Package: (\S+)$", r.stdout, re.M))
    return sorted(n for n in names if n not in found)


# ---------------------------------------------------------------------------------------------

def check_dockerfile(c, repo, binaries, keys, config):
    path = repo / "deploy" / "Dockerfile"
    if not c.check(path.exists(), "deploy/Dockerfile exists"):
        return
    stages = dockerfile_stages(path.read_text(encoding="utf-8"))
    c.check(len(stages) >= 2, "deploy/Dockerfile is multi-stage (build + runtime)")
    if len(stages) < 2:
        return
    for s in stages:
        c.check(re.fullmatch(r"debian:(12|bookworm)(-slim)?(@sha256:[0-9a-f]{64})?", s["base"]) is not None,
                f"stage {s['name'] or '?'} is FROM debian:12/bookworm (found {s['base']})")
    build, runtime = stages[0], stages[-1]
    names = {s["name"] for s in stages if s["name"]}

    build_pkgs = [p for op, rest in build["ins"] if op == "RUN" for p in apt_installs(rest)]
    runtime_pkgs = [p for op, rest in runtime["ins"] if op == "RUN" for p in apt_installs(rest)]
    wanted = build_packages(repo)
    c.check(sorted(build_pkgs) == sorted(wanted),
            "build stage installs exactly scripts/install-deps.sh BUILD_PACKAGES"
            f" (only in Dockerfile: {sorted(set(build_pkgs) - set(wanted))},"
            f" only in install-deps.sh: {sorted(set(wanted) - set(build_pkgs))})")
    dups = sorted({p for p in build_pkgs if build_pkgs.count(p) > 1})
    c.check(not dups, f"build stage lists each package once (duplicates: {dups})")
    c.check(not runtime_pkgs, f"runtime stage installs no packages (it copies the library closure): {runtime_pkgs}")
    build_runs = " ".join(rest for op, rest in build["ins"] if op == "RUN")
    c.check("deploy/runtime_closure.py" in build_runs and "bwthumb-server" in build_runs,
            "build stage writes the runtime root filesystem with deploy/runtime_closure.py")
    runtime_copies = [rest for op, rest in runtime["ins"] if op == "COPY" and "--from=" in rest]
    c.check(any(re.search(r"\s/\s*$", rest) for rest in runtime_copies),
            f"runtime stage copies that root filesystem to / ({runtime_copies})")
    c.check(any(re.search(r"\bldconfig\b", rest) for op, rest in runtime["ins"] if op == "RUN"),
            "runtime stage runs ldconfig (the closure's /etc/ld.so.conf.d entry)")

    all_pkgs = sorted(set(build_pkgs) | set(runtime_pkgs))
    missing = apt_missing(all_pkgs)
    c.check(not missing, f"every package in deploy/Dockerfile exists in Debian 12 (apt-cache show fails for {missing})")

    # COPY sources.
    ignore_file = repo / "deploy" / "Dockerfile.dockerignore"
    ignore = []
    if ignore_file.exists():
        ignore = [line.strip() for line in ignore_file.read_text(encoding="utf-8").splitlines()
                  if line.strip() and not line.strip().startswith("#")]
    copied_config = False
    for s in stages:
        for op, rest in s["ins"]:
            if op not in ("COPY", "ADD"):
                continue
            flags, sources, dest = copy_args(rest)
            from_flag = [f for f in flags if f.startswith("--from=")]
            if from_flag:
                src_stage = from_flag[0].split("=", 1)[1]
                c.check(src_stage in names, f"COPY {from_flag[0]} names a stage of the Dockerfile")
                continue
            for src in sources:
                rel = re.sub(r"^(\./)+", "", src).rstrip("/") or "."
                c.check((repo / rel).exists(), f"COPY source {src} exists in the repository")
                c.check(dockerignore_allows(ignore, rel),
                        f"COPY source {src} is not excluded by deploy/Dockerfile.dockerignore")
                if rel == "config/bwthumb.json" and dest == "/etc/bwthumb/bwthumb.json" and s is runtime:
                    copied_config = True
    c.check(copied_config, "runtime stage copies config/bwthumb.json to /etc/bwthumb/bwthumb.json")

    # Runtime settings.
    rt = {}
    for op, rest in runtime["ins"]:
        rt.setdefault(op, []).append(rest)
    env = {}
    for rest in rt.get("ENV", []):
        for item in shlex.split(rest):
            if "=" in item:
                k, _, v = item.partition("=")
                env[k] = v
    c.check(env.get("BWTHUMB_HOST") == "0.0.0.0", "runtime ENV BWTHUMB_HOST=0.0.0.0")
    for k in env:
        problem = deploylib.env_key_problem(k, keys)
        c.check(problem is None, f"Dockerfile ENV {k}: {problem}")
    if "BWTHUMB_CONFIG" in env:
        c.check(env["BWTHUMB_CONFIG"] == "/etc/bwthumb/bwthumb.json", "BWTHUMB_CONFIG points at the copied config")
    port = deploylib.effective(config, env, "port")
    exposed = [w.split("/")[0] for rest in rt.get("EXPOSE", []) for w in rest.split()]
    c.check(str(port) in exposed, f"EXPOSE {port} (the configured port); found {exposed}")
    users = rt.get("USER", [])
    c.check(bool(users) and users[-1].split(":")[0] not in ("root", "0"), f"runtime runs as a non-root USER ({users})")
    c.check(rt.get("STOPSIGNAL") == ["SIGTERM"], "STOPSIGNAL SIGTERM (the server drains on it)")
    admin_port = deploylib.effective(config, env, "admin_port")
    c.check(str(admin_port) in exposed, f"EXPOSE {admin_port} (the configured admin_port); found {exposed}")
    hc = " ".join(rt.get("HEALTHCHECK", []))
    c.check("/healthz" in hc, "HEALTHCHECK probes /healthz")
    c.check(str(admin_port) in hc and "BWTHUMB_ADMIN_PORT" in hc,
            f"HEALTHCHECK uses the configured admin_port {admin_port} (following BWTHUMB_ADMIN_PORT)")
    m = re.search(r"CMD\s+(\[.*\]|.*)", hc)
    if c.check(m is not None, "HEALTHCHECK has a CMD"):
        cmd = m.group(1)
        words = __import__("json").loads(cmd) if cmd.startswith("[") else shlex.split(cmd)
        tool = os.path.basename(words[0]) if words else ""
        c.check(tool in ESSENTIAL_TOOLS or TOOL_PACKAGES.get(tool) in runtime_pkgs,
                f"HEALTHCHECK tool '{tool}' is Essential in Debian or installed in the runtime stage")
        for t, pkg in TOOL_PACKAGES.items():
            if re.search(rf"(^|[\s\"'/]){t}\s", cmd):
                c.check(pkg in runtime_pkgs, f"HEALTHCHECK uses {t}: package {pkg} is installed in the runtime stage")
    ep = " ".join(rt.get("ENTRYPOINT", []) + rt.get("CMD", []))
    c.check("bwthumb-server" in ep, "ENTRYPOINT/CMD starts bwthumb-server")
    c.check(any(re.search(r"\buseradd\b", r) for r in rt.get("RUN", [])), "runtime stage creates its user")

    # Shared libraries: the closure covers ldd, every library comes from a package, and it runs.
    try:
        libs = runtime_closure.closure(binaries)
    except RuntimeError as e:
        c.check(False, str(e))
        return
    c.check(bool(libs), f"ldd resolves the libraries of {', '.join(map(str, binaries))}")
    check_rootfs_runs(c, binaries, libs)


CUBE_OFF = """OFF
8 12 0
-1 -1 -1
1 -1 -1
1 1 -1
-1 1 -1
-1 -1 1
1 -1 1
1 1 1
-1 1 1
3 0 2 1
3 0 3 2
3 4 5 6
3 4 6 7
3 0 1 5
3 0 5 4
3 2 3 7
3 2 7 6
3 1 2 6
3 1 6 5
3 0 4 7
3 0 7 3
"""


def free_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def check_rootfs_runs(c, binaries, libs):
    """The image's root filesystem minus the base image's userland: runtime_closure's output plus
    the base packages' libraries and the loader. Under chroot nothing else is reachable, so a
    library the closure misses (also one loaded with dlopen on these paths) fails here."""
    if os.geteuid() != 0 or not shutil.which("chroot") or not shutil.which("ldconfig"):
        print("SKIP: the chroot run of the runtime root filesystem needs root (chroot, ldconfig)")
        return
    import tempfile
    import time
    import urllib.request
    with tempfile.TemporaryDirectory(prefix="bwthumb-rootfs-") as tmp:
        root = pathlib.Path(tmp)
        runtime_closure.write_rootfs(root, [str(b) for b in binaries])
        base_dir = root / "lib/x86_64-linux-gnu"
        base_dir.mkdir(parents=True)
        for so, path, pkg in libs:
            if pkg in runtime_closure.BASE_PACKAGES:
                shutil.copyfile(os.path.realpath(path), base_dir / so)
        interp = runtime_closure.ldd(binaries[0])[1]
        if not c.check(interp is not None, "ldd names the program interpreter"):
            return
        (root / interp.lstrip("/")).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(os.path.realpath(interp), root / interp.lstrip("/"))
        (root / interp.lstrip("/")).chmod(0o755)
        (root / "etc/ld.so.conf").write_text("include /etc/ld.so.conf.d/*.conf\n/lib/x86_64-linux-gnu\n")
        (root / "tmp").mkdir(mode=0o1777)
        subprocess.run(["ldconfig", "-r", str(root)], check=True)
        (root / "cube.off").write_text(CUBE_OFF)
        cli = [b for b in binaries if b.name == "bwthumb"]
        if cli:
            r = subprocess.run(["chroot", str(root), "/usr/local/bin/bwthumb", "render", "/cube.off", "-o",
                                "/tmp/cube.png", "--size", "64"], capture_output=True, text=True, timeout=60)
            out = root / "tmp/cube.png"
            c.check(r.returncode == 0 and out.exists() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n",
                    f"the CLI renders a cube to PNG under chroot of the runtime root filesystem"
                    f" (exit {r.returncode}: {r.stderr.strip()[:300]})")
        port, admin = free_port(), free_port()
        server = subprocess.Popen(["chroot", str(root), "/usr/local/bin/bwthumb-server", "--host=127.0.0.1",
                                   f"--port={port}", f"--admin_port={admin}", "--model_dir=/tmp/models"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        ok, why = False, ""
        try:
            for _ in range(100):
                if server.poll() is not None:
                    why = f"exit {server.returncode}: {server.stderr.read().strip()[:300]}"
                    break
                try:
                    with urllib.request.urlopen(f"http://127.0.0.1:{admin}/healthz", timeout=2) as resp:
                        ok = resp.status == 200
                        break
                except OSError as e:
                    why = str(e)
                    time.sleep(0.1)
        finally:
            if server.poll() is None:
                server.terminate()
                try:
                    server.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    server.kill()
                    server.wait()
        c.check(ok, f"the server starts under chroot of the runtime root filesystem and /healthz is 200 ({why})")


def seconds(value):
    m = re.fullmatch(r"(\d+)\s*(ms|s|m|min)?", value.strip())
    if not m:
        return None
    n = int(m.group(1))
    return {"ms": n / 1000, "s": n, None: n, "m": 60 * n, "min": 60 * n}[m.group(2)]


def check_systemd(c, repo, keys, config):
    unit = repo / "deploy" / "systemd" / "bwthumb.service"
    envf = repo / "deploy" / "systemd" / "bwthumb.env.example"
    if not (c.check(unit.exists(), "deploy/systemd/bwthumb.service exists")
            and c.check(envf.exists(), "deploy/systemd/bwthumb.env.example exists")):
        return
    settings = {}
    for line in unit.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line and not line.startswith(("#", ";", "[")) and "=" in line:
            k, _, v = line.partition("=")
            settings.setdefault(k.strip(), []).append(v.strip())
    env = deploylib.parse_env_file(envf)
    for k in env:
        problem = deploylib.env_key_problem(k, keys)
        c.check(problem is None and k.startswith("BWTHUMB_"), f"env example {k}: {problem or 'not a BWTHUMB_ option'}")
    get = lambda k: settings.get(k, [""])[-1]  # noqa: E731
    deadline = deploylib.effective(config, env, "deadline_ms") / 1000
    drain = deploylib.effective(config, env, "drain_ms") / 1000
    stop = seconds(get("TimeoutStopSec"))
    c.check(stop is not None and stop > deadline + drain,
            f"TimeoutStopSec ({get('TimeoutStopSec')}) > deadline_ms + drain_ms ({deadline + drain:g} s)")
    c.check(get("KillSignal") == "SIGTERM", "KillSignal=SIGTERM")
    c.check(get("Restart") == "on-failure", "Restart=on-failure")
    c.check(get("DynamicUser") == "yes" or get("User") not in ("", "root", "0"), "runs as DynamicUser or a service user")
    for k, v in (("NoNewPrivileges", "yes"), ("ProtectSystem", "strict"), ("PrivateTmp", "yes")):
        c.check(get(k) == v, f"{k}={v}")
    c.check(bool(get("MemoryMax")), "MemoryMax is set")
    c.check("/etc/bwthumb/bwthumb.json" in get("ExecStart"), "ExecStart reads /etc/bwthumb/bwthumb.json")
    c.check(get("EnvironmentFile").lstrip("-") == "/etc/bwthumb/bwthumb.env", "EnvironmentFile=/etc/bwthumb/bwthumb.env")
    if shutil.which("systemd-analyze"):
        # Verify syntax with an existing binary substituted (the real one is not installed here).
        text = unit.read_text(encoding="utf-8").replace("/usr/local/bin/bwthumb-server", "/bin/true")
        import tempfile
        with tempfile.TemporaryDirectory() as d:
            p = pathlib.Path(d) / "bwthumb.service"
            p.write_text(text, encoding="utf-8")
            r = subprocess.run(["systemd-analyze", "verify", str(p)], capture_output=True, text=True)
            c.check(r.returncode == 0 and "nknown" not in r.stderr,
                    f"systemd-analyze verify accepts the unit: {r.stderr.strip()}")


def nginx_size(value):
    m = re.fullmatch(r"(\d+)([kKmMgG]?)", value)
    mult = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30}[m.group(2).lower()]
    return int(m.group(1)) * mult


def check_nginx(c, repo, config):
    conf = repo / "deploy" / "nginx" / "bwthumb.conf"
    if not c.check(conf.exists(), "deploy/nginx/bwthumb.conf exists"):
        return
    text = "\n".join(line.split("#", 1)[0] for line in conf.read_text(encoding="utf-8").splitlines())
    d = {}
    for m in re.finditer(r"^\s*([a-z_0-9]+)\s+([^;{]*);", text, re.M):
        d.setdefault(m.group(1), []).append(m.group(2).strip())
    get = lambda k: d.get(k, [""])[-1]  # noqa: E731
    upstream = re.search(r"upstream\s+(\S+)\s*\{(.*?)\}", text, re.S)
    if c.check(upstream is not None, "an upstream block"):
        servers = re.findall(r"^\s*server\s+(\S+)", upstream.group(2), re.M)
        c.check(len(servers) >= 2, f"the upstream lists several instances ({servers})")
        c.check(re.search(r"^\s*keepalive\s+\d+\s*;", upstream.group(2), re.M) is not None,
                "keep-alive connections to the upstreams")
        c.check(f"http://{upstream.group(1)}" in get("proxy_pass") or
                any(f"http://{upstream.group(1)}" in v for v in d.get("proxy_pass", [])),
                "proxy_pass goes to the upstream")
    c.check(get("proxy_http_version") == "1.1", "proxy_http_version 1.1 (upstream keep-alive)")
    c.check(any(re.fullmatch(r'Connection\s+""', v) for v in d.get("proxy_set_header", [])),
            'proxy_set_header Connection "" (upstream keep-alive)')
    size = get("client_max_body_size")
    c.check(bool(size) and nginx_size(size) == int(config["max_body_bytes"]),
            f"client_max_body_size ({size}) = max_body_bytes ({config['max_body_bytes']})")
    nu = get("proxy_next_upstream").split()
    for w in ("error", "timeout", "non_idempotent"):
        c.check(w in nu, f"proxy_next_upstream includes {w}")
    # A retried 503 counts as a failure of the instance (max_fails): under overload every instance
    # would be marked down and clients would get 502 "no live upstreams" instead of 503 + Retry-After.
    c.check("http_503" not in nu, "proxy_next_upstream does not include http_503 (busy must reach the client, not 502)")
    # Load shedding at the edge: beyond what the instances hold, nginx answers 503 + Retry-After.
    lc = get("limit_conn").split()
    c.check(len(lc) == 2 and lc[1].isdigit(), f"limit_conn ZONE N bounds the requests in flight ({get('limit_conn')})")
    c.check(any(lc and v.split()[-1].startswith(f"zone={lc[0]}:") for v in d.get("limit_conn_zone", [])),
            "limit_conn uses a defined limit_conn_zone")
    c.check(get("limit_conn_status") == "503", "limit_conn_status 503 (busy) is explicit")
    busy = re.search(r"location\s+@busy\s*\{(.*?)\}", text, re.S)
    c.check(busy is not None and re.search(r"add_header\s+Retry-After\s+\d+\s+always", busy.group(1)) is not None
            and "return 503" in busy.group(1), "nginx's own 503 carries Retry-After (location @busy)")
    c.check(re.search(r"error_page\s+503\s+@busy", text) is not None, "error_page 503 @busy")
    c.check(get("proxy_intercept_errors") in ("", "off"), "upstream 503s pass unchanged (no proxy_intercept_errors)")
    tries = get("proxy_next_upstream_tries")
    c.check(tries.isdigit() and int(tries) >= 2, f"proxy_next_upstream_tries >= 2 ({tries})")
    c.check(get("proxy_request_buffering") == "on", "proxy_request_buffering on (a retried POST body is replayable)")
    deadline = int(config["deadline_ms"]) / 1000
    rt = seconds(get("proxy_read_timeout"))
    c.check(rt is not None and rt > deadline, f"proxy_read_timeout ({get('proxy_read_timeout')}) > deadline ({deadline:g} s)")
    bt = seconds(get("client_body_timeout"))
    c.check(bt is not None and bt >= int(config["body_timeout_ms"]) / 1000, "client_body_timeout >= body_timeout_ms")
    st = seconds(get("proxy_send_timeout"))
    c.check(st is not None and st >= deadline, "proxy_send_timeout >= deadline")
    nt = seconds(get("proxy_next_upstream_timeout"))
    c.check(nt is not None and nt > deadline, "proxy_next_upstream_timeout > deadline")
    c.check("non_idempotent" not in conf.read_text() or "side effect" in conf.read_text(),
            "the conf says why retrying POST is safe")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repo", type=pathlib.Path, default=pathlib.Path(__file__).resolve().parents[2])
    ap.add_argument("--server", type=pathlib.Path, required=True, help="built bwthumb-server")
    ap.add_argument("--cli", type=pathlib.Path, help="built bwthumb (default: beside --server, if present)")
    ap.add_argument("--print-runtime-packages", action="store_true",
                    help="print the packages whose libraries the runtime closure copies, and exit")
    args = ap.parse_args()
    repo = args.repo.resolve()
    for tool in ("dpkg", "apt-cache", "ldd"):
        if not shutil.which(tool):
            deploylib.die_skip(f"{tool} is not available (not a Debian host)")
    binaries = [args.server]
    cli = args.cli or args.server.with_name("bwthumb")
    if cli.exists():
        binaries.append(cli)
    for b in binaries:
        if not b.exists():
            print(f"FAIL: {b} does not exist (build it first)")
            return 1

    if args.print_runtime_packages:
        for p in sorted({pkg for _, _, pkg in runtime_closure.closure(binaries)} - runtime_closure.BASE_PACKAGES):
            print(p)
        return 0

    c = deploylib.Checker("check_deploy")
    keys, source = deploylib.config_keys(repo, args.server)
    print(f"config keys from {source}: {len(keys)}")
    config = deploylib.load_config(repo)
    c.check(sorted(keys) == sorted(config), "config/bwthumb.json has exactly the server's options")
    check_dockerfile(c, repo, binaries, keys, config)
    check_systemd(c, repo, keys, config)
    check_nginx(c, repo, config)
    return c.finish()


if __name__ == "__main__":
    sys.exit(main())
