"""Install torch's CPU build into this interpreter's environment (``make install``'s first step).

A bare ``torch`` requirement from PyPI is the multi-GB CUDA build on Linux, so torch is installed
first and on its own:

1. torch at the pinned version already installed and a CPU build: nothing to do;
2. a wheel this machine's pip already holds (``--find-links`` or a local index, ``--no-index``:
   no network) is used when it is a CPU build (its version carries ``+cpu``);
3. otherwise the CPU wheel index (``--index-url``, the Makefile's ``TORCH_INDEX``).

Then the installed build is checked: with an index whose URL ends in ``/cpu`` (the default) a
CUDA build is an error. Run as ``python requirements/install_torch.py VERSION INDEX_URL``.
"""

from __future__ import annotations

import json
import subprocess
import sys


def _pip(*args: str, quiet: bool = True) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "pip", *args, *(["--quiet"] if quiet else [])]
    return subprocess.run(command, capture_output=True, text=True, check=False)


def _installed() -> tuple[str, str | None] | None:
    """(version, CUDA version or None) of the torch installed here, or None."""
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            "import json, torch; print(json.dumps([torch.__version__, torch.version.cuda]))",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if probe.returncode != 0:
        return None
    version, cuda = json.loads(probe.stdout.strip().splitlines()[-1])
    return str(version), cuda


def _local_cpu_wheel(version: str) -> str | None:
    """The exact version (``2.13.0+cpu``) of a CPU build of torch==version this machine's pip
    holds without the network, or None."""
    dry = _pip(
        "install",
        *("--dry-run", "--no-index", "--no-deps", "--ignore-installed", "--report", "-", "--quiet"),
        f"torch=={version}",
        quiet=False,
    )
    if dry.returncode != 0:
        return None
    try:
        report = json.loads(dry.stdout[dry.stdout.index("{") :])
    except ValueError:
        return None
    versions = [item.get("metadata", {}).get("version", "") for item in report.get("install", [])]
    return next((v for v in versions if v.split("+", 1)[0] == version and v.endswith("+cpu")), None)


def main(version: str, index_url: str) -> int:
    want_cpu = index_url.rstrip("/").endswith("/cpu")
    have = _installed()
    if have is not None and have[0].split("+", 1)[0] == version and (have[1] is None or not want_cpu):
        print(f"install_torch: torch {have[0]} is installed")
        return 0
    local = _local_cpu_wheel(version) if want_cpu else None
    if local is not None:
        # Pinned to the local build's exact version: no index can substitute the CUDA build.
        print(f"install_torch: torch {local} from this machine's wheels (no download)")
        result = _pip("install", f"torch=={local}")
    else:
        print(f"install_torch: torch {version} from {index_url}")
        if have is not None:  # a CUDA build of the same version would count as satisfied
            _pip("uninstall", "--yes", "torch")
        result = _pip("install", "--index-url", index_url, f"torch=={version}")
    if result.returncode != 0:
        sys.stderr.write(result.stdout + result.stderr)
        sys.stderr.write(
            f"install_torch: could not install torch=={version}; set TORCH_INDEX to a reachable CPU wheel index\n"
        )
        return 1
    have = _installed()
    if have is None:
        sys.stderr.write("install_torch: torch does not import after its install\n")
        return 1
    if want_cpu and have[1] is not None:
        sys.stderr.write(
            f"install_torch: torch {have[0]} is a CUDA {have[1]} build, not the CPU build; "
            f"pip install --index-url {index_url} torch=={version}\n"
        )
        return 1
    print(f"install_torch: torch {have[0]} ({'CPU' if have[1] is None else 'CUDA ' + have[1]} build)")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(f"usage: {sys.argv[0]} TORCH_VERSION INDEX_URL")
    sys.exit(main(sys.argv[1], sys.argv[2]))
