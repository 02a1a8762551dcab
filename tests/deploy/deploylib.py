# SPDX-License-Identifier: GPL-3.0-or-later
"""Shared helpers of the deployment checks (tests/deploy/check_*.py). Standard library only."""
import json
import pathlib
import re
import subprocess
import sys


class Checker:
    """Collects failures so one run reports every problem, not just the first."""

    def __init__(self, name):
        self.name = name
        self.failures = []
        self.passed = 0

    def check(self, ok, what):
        if ok:
            self.passed += 1
        else:
            self.failures.append(what)
            print(f"FAIL: {what}")
        return ok

    def finish(self):
        print(f"{self.name}: {self.passed} checks passed, {len(self.failures)} failed")
        return 1 if self.failures else 0


def load_config(repo):
    """config/bwthumb.json without its _comment keys."""
    with open(pathlib.Path(repo) / "config" / "bwthumb.json", encoding="utf-8") as f:
        return {k: v for k, v in json.load(f).items() if not k.startswith("_")}


def config_keys(repo, server=None):
    """The server's option names: from `bwthumb-server --help` when the binary runs, else parsed
    from configKeys() in server/src/config.cpp. Returns (keys, where they came from)."""
    if server:
        try:
            out = subprocess.run([str(server), "--help"], capture_output=True, text=True, timeout=20)
            for line in out.stdout.splitlines():
                if line.startswith("keys:"):
                    return line.split()[1:], f"{server} --help"
        except (OSError, subprocess.SubprocessError):
            pass
    src = (pathlib.Path(repo) / "server" / "src" / "config.cpp").read_text(encoding="utf-8")
    m = re.search(r"configKeys\(\)\s*\{.*?kKeys\s*\{(.*?)\};", src, re.S)
    if not m:
        raise SystemExit("cannot find configKeys() in server/src/config.cpp")
    return re.findall(r'"([a-z0-9_]+)"', m.group(1)), "server/src/config.cpp"


# BWTHUMB_* variables the server reads that are not options (see loadConfig in config.cpp).
NON_OPTION_ENV = {"BWTHUMB_CONFIG"}


def env_key_problem(name, keys):
    """None when BWTHUMB_<name> is accepted by the server, else why not."""
    if not name.startswith("BWTHUMB_"):
        return None
    if name in NON_OPTION_ENV:
        return None
    key = name[len("BWTHUMB_"):].lower()
    if key in keys:
        return None
    return f"{name} is not a server option (the server refuses to start on it); options: {' '.join(keys)}"


def parse_env_file(path):
    """KEY=VALUE lines of a systemd EnvironmentFile (comments and blanks ignored)."""
    env = {}
    for line in pathlib.Path(path).read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        k, _, v = line.partition("=")
        env[k.strip()] = v.strip().strip('"')
    return env


def effective(config, env, key):
    """Value of option `key` given the JSON defaults and BWTHUMB_* overrides in `env`."""
    name = "BWTHUMB_" + key.upper()
    return int(env[name]) if name in env else int(config[key])


def die_skip(why):
    print(f"SKIP: {why}")
    sys.exit(77)
