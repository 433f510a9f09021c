#!/usr/bin/env python3
"""The component rules of docs/architecture.md (and ../shared/docs/DESIGN.md §2), checked.

Every `#include` of every C/C++ file under a component's folders must name a header that the
component may use, and (given a build folder) every library's link dependencies must be ones the
component may have. The rules live here and only here; docs/architecture.md draws them.

  scripts/check_layering.py [--build-dir build]   exit 0: the tree obeys the rules; 1: it does
                                                 not (one line per violation: file:line, what)

Headers are classified by their path: `posecast/<component>/…` is that component's public
header; `posecast/v1/…` and `grpc/health/…` are the generated proto code; `<grpcpp/…>`,
`<grpc/…>`, `<google/protobuf/…>` are gRPC/Protobuf. A quoted include without a slash is a private
header next to the including file. Anything reaching into another folder (`"../…"`, `…/src/…`)
is always refused.
"""
import argparse
import json
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent  # --root replaces it (the script's tests)

# component -> (folders it owns, components whose public headers it may include).
# "grpc" stands for gRPC, Protobuf and the generated posecast.v1 / health code.
COMPONENTS = {
    "core": (["core"], {"core"}),
    "synth": (["synth"], {"core", "synth"}),
    "is900": (["sensor_agent/is900"], {"core", "is900"}),
    "proto": (["proto"], {"grpc"}),
    "server": (["server"], {"core", "synth", "server", "grpc"}),
    # client_sdk/bridge's public headers are posecast/bridge/… (posecast-bridge's engine).
    "client": (["client_sdk"], {"core", "client", "bridge", "grpc"}),
    "agent": (["sensor_agent"], {"core", "is900", "agent", "client", "grpc"}),
    "dbtools": (["database_tools"], {"core", "synth", "is900", "dbtools"}),
    # Tests: each folder may use what its library may, plus the shared test helpers.
    "tests/core": (["tests/core"], {"core", "tests"}),
    "tests/synth": (["tests/synth"], {"core", "synth", "tests"}),
    "tests/fuzz": (["tests/fuzz"], {"core", "synth", "is900", "agent", "server", "tests"}),
    "tests/dbtools": (["tests/database_tools"], {"core", "synth", "is900", "dbtools", "tests"}),
    "tests/is900": (["tests/agent/is900"], {"core", "is900", "tests"}),
    "tests/bench": (["tests/bench"], {"core", "synth", "is900", "tests"}),
    "tests/e2e": (["tests/server", "tests/client", "tests/agent", "tests/ops", "tests/common",
                   "tests/cluster", "tests/web", "tests/bridge", "tests/interop"],
                  {"core", "synth", "is900", "server", "client", "bridge", "agent", "grpc",
                   "tests"}),
}

# Third-party headers a component may use (by include prefix); anything not listed is free.
RESTRICTED_THIRD_PARTY = {
    "ceres/": {"synth", "tests/synth", "tests/bench"},
    "flann/": {"synth"},
    "hidapi/": {"agent", "tests/e2e"},
    "spdlog/": {"server"},
    "httplib.h": {"server", "tests/e2e", "client"},
    # The NATS C client: the server component's cluster and edge only (docs/scale-out.md).
    "nats/": {"server"},
    "nats.h": {"server"},
}

# Library (CMake target) -> the posecast libraries it may link (directly or not).
LIBRARIES = {
    "posecast_core": set(),
    "posecast_synth_formats": {"posecast_core"},
    "posecast_synth": {"posecast_core", "posecast_synth_formats"},
    "posecast_is900": {"posecast_core"},
    "posecast_proto": set(),
    "posecast_tokens": {"posecast_core"},
    "posecast_service": {"posecast_core", "posecast_synth_formats", "posecast_synth",
                         "posecast_proto", "posecast_tokens"},
    "posecast_edge": {"posecast_core", "posecast_synth_formats", "posecast_synth",
                      "posecast_proto", "posecast_tokens", "posecast_service"},
    "posecast_client": {"posecast_core", "posecast_proto"},
    "posecast_web": {"posecast_core", "posecast_proto", "posecast_client"},
    "posecast_bridge": {"posecast_core", "posecast_proto", "posecast_client"},
    "posecast_agent_core": {"posecast_core", "posecast_is900"},
    "posecast_agent": {"posecast_core", "posecast_is900", "posecast_agent_core",
                       "posecast_client", "posecast_proto"},
    "posecast_dbtools": {"posecast_core", "posecast_synth_formats", "posecast_synth",
                         "posecast_is900"},
}

INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]')
SOURCE_SUFFIXES = {".h", ".hpp", ".cc", ".cpp", ".c"}


def owner(path: pathlib.Path):
    """The component owning `path` (the longest folder match), or None."""
    rel = path.relative_to(ROOT).as_posix()
    best = None
    for name, (folders, _) in COMPONENTS.items():
        for folder in folders:
            if rel.startswith(folder + "/") and (best is None or len(folder) > best[1]):
                best = (name, len(folder))
    return best[0] if best else None


def classify(delim: str, header: str):
    """What an include names: ('component', name), ('third', prefix), ('private', None),
    ('reach', None) for a path into another folder, or ('system', None)."""
    if ".." in header.split("/") or "/src/" in header or header.startswith("src/"):
        return ("reach", None)
    for prefix in ("grpcpp/", "grpc/", "google/protobuf/", "posecast/v1/"):
        if header.startswith(prefix):
            return ("component", "grpc")
    match = re.match(r"posecast/([a-z0-9_]+)/", header)
    if match:
        return ("component", match.group(1))
    for prefix in RESTRICTED_THIRD_PARTY:
        if header.startswith(prefix):
            return ("third", prefix)
    if delim == '"' and "/" not in header:
        return ("private", None)
    if header.startswith("tests/") or header in ("fuzz_check.h", "mirror_check.h"):
        return ("component", "tests")
    return ("system", None)


def check_includes(files):
    problems = []
    for path in files:
        comp = owner(path)
        if comp is None:
            continue
        allowed = COMPONENTS[comp][1]
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            match = INCLUDE.match(line)
            if not match:
                continue
            delim, header = match.groups()
            kind, what = classify(delim, header)
            where = f"{path.relative_to(ROOT)}:{number}"
            if kind == "reach":
                problems.append(f"{where}: '{header}' reaches into another folder; include a "
                                "public header (posecast/<component>/…) instead")
            elif kind == "component" and what not in allowed:
                problems.append(f"{where}: {comp} may not include '{header}' ({what}); "
                                f"{comp} may use {', '.join(sorted(allowed))}")
            elif kind == "third" and comp not in RESTRICTED_THIRD_PARTY[what]:
                problems.append(f"{where}: {comp} may not include '{header}' (only "
                                f"{', '.join(sorted(RESTRICTED_THIRD_PARTY[what]))} may)")
    return problems


def check_links(build_dir: pathlib.Path):
    """Each posecast library's transitive posecast dependencies, from CMake's file API."""
    query = build_dir / ".cmake/api/v1/query/codemodel-v2"
    query.parent.mkdir(parents=True, exist_ok=True)
    query.touch()
    subprocess.run(["cmake", str(build_dir)], check=True, stdout=subprocess.DEVNULL)
    reply = build_dir / ".cmake/api/v1/reply"
    index = max(reply.glob("index-*.json"))
    codemodel = json.loads((reply / json.loads(index.read_text())["reply"]
                            ["codemodel-v2"]["jsonFile"]).read_text())
    targets = {}
    for target in codemodel["configurations"][0]["targets"]:
        data = json.loads((reply / target["jsonFile"]).read_text())
        targets[data["id"]] = data
    names = {tid: t["name"] for tid, t in targets.items()}
    problems = []
    for tid, target in targets.items():
        name = target["name"]
        if name not in LIBRARIES:
            continue
        deps = {names[d["id"]] for d in target.get("dependencies", []) if d["id"] in names}
        for dep in sorted(deps):
            if dep.startswith("posecast_") and dep in LIBRARIES and dep not in LIBRARIES[name]:
                problems.append(f"{name} depends on {dep}; {name} may depend on "
                                f"{', '.join(sorted(LIBRARIES[name])) or 'no posecast library'}")
    return problems


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--build-dir", type=pathlib.Path,
                        help="also check the libraries' link dependencies in this build")
    parser.add_argument("--root", type=pathlib.Path, help="the source tree (default: this one)")
    parser.add_argument("files", nargs="*", type=pathlib.Path,
                        help="check only these files (default: every tracked source)")
    args = parser.parse_args()
    global ROOT
    if args.root:
        ROOT = args.root.resolve()
    if args.files:
        files = [f.resolve() for f in args.files]
    else:
        listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                                capture_output=True, text=True)
        names = (listed.stdout.split() if listed.returncode == 0 else
                 [p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*") if p.is_file()])
        files = [ROOT / f for f in names if pathlib.Path(f).suffix in SOURCE_SUFFIXES
                 and (ROOT / f).exists() and not f.startswith("build")]
    problems = check_includes(files)
    if args.build_dir:
        problems += check_links(args.build_dir.resolve())
    for problem in problems:
        print(problem)
    if problems:
        print(f"check_layering: {len(problems)} violation(s) of the component rules "
              "(scripts/check_layering.py, docs/architecture.md)", file=sys.stderr)
        return 1
    print(f"check_layering: {len(files)} files obey the component rules")
    return 0


if __name__ == "__main__":
    sys.exit(main())
