#!/usr/bin/python3
"""check_layers.py [--root DIR] — fails (exit 1) when a source file of the product includes a
header of a layer it may not depend on, or when a product library links one.

The layers and what each may use are the table below (docs/architecture.md draws it). A file's
layer is the folder it lives in; an included header's layer is the library folder under
`cablecue/` in its include path (`cablecue/qp/…` is the QP solver's), or `tools` when the header
is one of the tools' own (found under tools/). Tests and benchmarks may use every layer; nothing
of the product may use tools. Each violation is printed as FILE:LINE: what, rule.
"""
import argparse
import os
import re
import sys

# Layer → the layers it may include and link (besides itself).
ALLOWED = {
    "model": set(),
    "qp": {"model"},  # the size constants of cablecue/model/types.hpp
    "plant": {"model"},
    "estimator": {"model"},
    "control": {"model", "qp"},
    "platform": set(),
    "formats": {"model", "control"},
    "drivers": {"model", "platform"},
    "config": {"model", "qp", "plant", "estimator", "control", "formats", "drivers"},
    "emulation": {"model", "drivers"},
    "daemon": {"model", "qp", "estimator", "control", "formats", "drivers", "config", "platform"},
}
# Folder (relative to the root) → layer, longest prefix first.
FOLDERS = [
    ("core/model/", "model"),
    ("core/qp/", "qp"),
    ("core/plant/", "plant"),
    ("core/estimator/", "estimator"),
    ("core/control/", "control"),
    ("platform/", "platform"),
    ("formats/", "formats"),
    ("drivers/", "drivers"),
    ("config/", "config"),
    ("emulation/", "emulation"),
    ("daemon/", "daemon"),
]
SOURCE = re.compile(r"\.(c|cc|cpp|h|hh|hpp)$")
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"')
LIBRARY = re.compile(r"add_library\(\s*(cablecue_\w+)")
LINK = re.compile(r"target_link_libraries\(\s*(cablecue_\w+)([^)]*)\)", re.S)


def layer_of_file(rel):
    for prefix, layer in FOLDERS:
        if rel.startswith(prefix):
            return layer
    return None


def tool_headers(root):
    """Relative names under which the tools' own headers can be included."""
    names = set()
    for d, _, files in os.walk(os.path.join(root, "tools")):
        for f in files:
            if f.endswith((".hpp", ".h")):
                rel = os.path.relpath(os.path.join(d, f), os.path.join(root, "tools"))
                parts = rel.split(os.sep)
                for i in range(len(parts)):
                    names.add("/".join(parts[i:]))
    return names


def included_layer(header, includer_dir, tools):
    """The layer of an included header: the library folder of a `cablecue/<library>/` header,
    `tools` for a header of the tools, None for a header beside the includer or a library's."""
    m = re.match(r"cablecue/(\w+)/", header)
    if m:
        return m.group(1)
    if os.path.exists(os.path.join(includer_dir, header)):
        local = os.path.normpath(os.path.join(includer_dir, header))
        return "tools" if f"{os.sep}tools{os.sep}" in local else None
    return "tools" if header in tools else None


def check_includes(root, tools, problems):
    for prefix, layer in FOLDERS:
        top = os.path.join(root, prefix)
        for d, _, files in os.walk(top):
            for f in sorted(files):
                if not SOURCE.search(f):
                    continue
                path = os.path.join(d, f)
                rel = os.path.relpath(path, root)
                if layer_of_file(rel) != layer:
                    continue  # a deeper, more specific folder's file
                with open(path, encoding="utf-8", errors="replace") as fh:
                    for n, line in enumerate(fh, 1):
                        m = INCLUDE.match(line)
                        if not m:
                            continue
                        header = m.group(1)
                        used = included_layer(header, d, tools)
                        if used is None or used == layer:
                            continue
                        if used not in ALLOWED.get(layer, set()):
                            problems.append(
                                f"{rel}:{n}: includes \"{header}\" ({used}); the {layer} layer may "
                                f"use only {sorted(ALLOWED[layer]) or 'nothing of ours'}")


def check_links(root, problems):
    libraries = {}
    for prefix, layer in FOLDERS:
        for d, _, files in os.walk(os.path.join(root, prefix)):
            if "CMakeLists.txt" in files:
                text = open(os.path.join(d, "CMakeLists.txt"), encoding="utf-8").read()
                for name in LIBRARY.findall(text):
                    libraries[name] = (layer, os.path.relpath(os.path.join(d, "CMakeLists.txt"), root))
    for d, _, files in os.walk(os.path.join(root, "tools")):
        if "CMakeLists.txt" in files:
            text = open(os.path.join(d, "CMakeLists.txt"), encoding="utf-8").read()
            for name in LIBRARY.findall(text):
                libraries[name] = ("tools", os.path.relpath(os.path.join(d, "CMakeLists.txt"), root))
    for name, (layer, cmake) in sorted(libraries.items()):
        if layer == "tools":
            continue
        text = open(os.path.join(root, cmake), encoding="utf-8").read()
        for target, args in LINK.findall(text):
            if target != name:
                continue
            for dep in re.findall(r"cablecue_\w+", args):
                if dep == "cablecue_options" or dep not in libraries:
                    continue
                dep_layer = libraries[dep][0]
                if dep_layer != layer and dep_layer not in ALLOWED.get(layer, set()):
                    problems.append(f"{cmake}: {name} ({layer}) links {dep} ({dep_layer}); the "
                                    f"{layer} layer may use only {sorted(ALLOWED[layer]) or 'nothing of ours'}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=os.path.join(os.path.dirname(__file__), "..", ".."))
    args = parser.parse_args()
    root = os.path.abspath(args.root)
    problems = []
    check_includes(root, tool_headers(root), problems)
    check_links(root, problems)
    for p in problems:
        print(p)
    if problems:
        print(f"check_layers: {len(problems)} forbidden dependencies")
        return 1
    print("check_layers: every include and link follows the layers")
    return 0


if __name__ == "__main__":
    sys.exit(main())
