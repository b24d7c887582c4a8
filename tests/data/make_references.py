"""Render the Mitsuba 3 references of the transport tests: tests/data/reference/<name>.exr for
every scene of scenes/tests/ (ALGORITHM.md Part A.2: the sum E + D + V + R against Mitsuba 3
``volpath`` on the same XML). The tests only read the stored files; Mitsuba is not needed to
run them.

Run it with vrlcl's Python and point it at a Python that has Mitsuba::

    python3 -m venv /tmp/mi && /tmp/mi/bin/pip install mitsuba numpy OpenEXR
    VRLCL_MITSUBA_PYTHON=/tmp/mi/bin/python .venv/bin/python tests/data/make_references.py [NAME ...]

NAME is a key of REFERENCES (default: all). Each reference is the mean of BATCHES independent
Mitsuba renders (seeds differ) at the scene's default resolution (48 x 48, box pixel filter), with the variance of that mean in
``variance.R/G/B`` and ``vrlcl.passes`` = BATCHES in the header (vrlcl.experiments.reference's
layout, see :func:`vrlcl.experiments.reference.render_mitsuba`). ``references.json`` next to the EXRs records what was
rendered: spp, batches, variant, seconds, Mitsuba version.
"""
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from vrlcl.experiments.reference import render_mitsuba  # noqa: E402

OUT = ROOT / "tests" / "data" / "reference"
SCENES = ROOT / "scenes" / "tests"
BATCHES = 64
# output name: (scene in scenes/tests/, total samples per pixel, defines). The sample counts are
# chosen so that the whole set renders in about 16 minutes on the 2-core development machine
# with scalar_rgb; with Debian's libllvm19 installed, llvm_ad_rgb is used (references.json says
# which variant made each file).
REFERENCES = {
    "no-media": ("no-media", 32768, {}),
    "fog-ball": ("fog-ball", 32768, {}),
    "glass-medium": ("glass-medium", 32768, {}),
    "mirror-fog": ("mirror-fog", 32768, {}),
    "metal-glass-fog": ("metal-glass-fog", 32768, {}),
    "sun-fog": ("sun-fog", 32768, {}),
    "fog-room": ("fog-room", 16384, {}),
    "diffuse-room-depth3": ("diffuse-room", 16384, {"max_depth": 3}),
    "spot-fog": ("spot-fog", 262144, {}),   # llvm_ad_rgb, 14 min; 16384 spp were 3x low beside the cone
    "rough-fog": ("rough-fog", 32768, {}),
    "plastic-fog": ("plastic-fog", 32768, {}),
    "sky-fog": ("sky-fog", 32768, {}),
    "envmap-fog": ("envmap-fog", 32768, {}),
    "disk-fog": ("disk-fog", 262144, {}),  # llvm_ad_rgb, 3 min; 32768 spp left bench transport's MSE of vrlcl unresolved (n/a)
    "tube-fog": ("tube-fog", 262144, {}),  # 32768 spp left the floor beside the ring, lit over its side only, heavy-tailed
    "frosted-fog": ("frosted-fog", 65536, {}),
    "texture-fog": ("texture-fog", 32768, {}),
    "gloss-fog": ("gloss-fog", 32768, {}),
}


def main(names):
    OUT.mkdir(parents=True, exist_ok=True)
    manifest_path = OUT / "references.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    for name in names or sorted(REFERENCES):
        scene, spp, defines = REFERENCES[name]
        xml = SCENES / f"{scene}.xml"
        t0 = time.perf_counter()
        info = render_mitsuba(xml, OUT / f"{name}.exr", spp, passes=BATCHES, defines=defines)
        info["wall_seconds"] = time.perf_counter() - t0
        info["scene"] = f"scenes/tests/{scene}.xml"
        manifest[name] = info
        manifest_path.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
        print(f"{name}: {info['spp']} spp in {info['batches']} batches, {info['variant']}, "
              f"{info['seconds']:.0f} s, rfilter {info['rfilter']}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
