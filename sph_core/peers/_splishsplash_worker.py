"""Run one SPlisHSPlasH scene headless; started by :func:`sph_core.peers.splishsplash.run`
in its own process (with the GL dispatch library preloaded and OMP_NUM_THREADS set).

``python -m sph_core.peers._splishsplash_worker SCENE_JSON OUTPUT_DIR STOP_AT``; the
simulator prints its log and timers on stdout.
"""

import sys


def main(argv: list[str]) -> int:
    scene, out_dir, stop_at = argv
    import pysplishsplash

    base = pysplishsplash.Exec.SimulatorBase()
    base.init(
        ["splishsplash", "--no-gui", "--no-initial-pause", "--stopAt", stop_at, "--output-dir", out_dir, scene],
        "sphbench peer",
    )
    base.run()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
