"""Surface materials of the simulated scenes: colour, gloss and how they treat the D435's IR pattern.

Each material is one row of ``MATERIALS`` (float64), read by the numba kernels by column index:

``R, G, B``      diffuse albedo in [0, 1]
``KS``           specular strength (Phong), scaled per glare level for floors
``SHININESS``    Phong exponent; a low exponent is a broad, wet-looking lobe
``TEXTURE``      0 plain, 1 square tiles with grout, 2 epoxy speckle, 3 wood grain, 4 carton, 5 cloth
``IR_ALBEDO``    how much of the projected IR pattern comes back (dark fabric ~0.3)
``GLOSSY``       1 for surfaces whose mirror image of lights confuses the stereo matcher
"""

from __future__ import annotations

import numpy as np

R, G, B, KS, SHININESS, TEXTURE, IR_ALBEDO, GLOSSY = range(8)

FLOOR_EPOXY = 0
FLOOR_TILE = 1
WALL = 2
WALL_ACCENT = 3
DOOR = 4
CARTON = 5
PILLAR = 6
WOOD = 7
FABRIC_DARK = 8
CEILING = 9
GLASS = 10
WINDOW = 11
METAL = 12
PLANT = 13
CLOTH_BLUE = 14
CLOTH_WHITE = 15

MATERIAL_NAMES: tuple[str, ...] = (
    "floor_epoxy",
    "floor_tile",
    "wall",
    "wall_accent",
    "door",
    "carton",
    "pillar",
    "wood",
    "fabric_dark",
    "ceiling",
    "glass",
    "window",
    "metal",
    "plant",
    "cloth_blue",
    "cloth_white",
)

# fmt: off
MATERIALS = np.array(
    [
        # R     G     B     KS    SHIN   TEX  IR    GLOSSY
        [0.55, 0.57, 0.60, 0.90, 60.0, 2.0, 0.90, 1.0],  # polished epoxy floor
        [0.78, 0.76, 0.72, 0.80, 80.0, 1.0, 0.90, 1.0],  # glossy ceramic tile
        [0.86, 0.85, 0.80, 0.04, 8.0, 0.0, 1.00, 0.0],  # painted wall
        [0.45, 0.58, 0.70, 0.06, 10.0, 0.0, 0.95, 0.0],  # accent wall
        [0.55, 0.38, 0.22, 0.15, 20.0, 3.0, 0.85, 0.0],  # wooden door
        [0.70, 0.55, 0.35, 0.02, 4.0, 4.0, 0.95, 0.0],  # cardboard box
        [0.75, 0.75, 0.75, 0.10, 15.0, 0.0, 1.00, 0.0],  # concrete pillar
        [0.60, 0.45, 0.30, 0.25, 30.0, 3.0, 0.90, 0.0],  # varnished wood furniture
        [0.12, 0.12, 0.14, 0.01, 4.0, 0.0, 0.30, 0.0],  # dark fabric (weak IR return)
        [0.92, 0.92, 0.92, 0.00, 1.0, 0.0, 1.00, 0.0],  # ceiling
        [0.80, 0.92, 0.90, 0.90, 200.0, 0.0, 0.05, 1.0],  # glass (tint in RGB, IR passes)
        [1.00, 1.00, 1.00, 0.00, 1.0, 0.0, 0.00, 0.0],  # window opening: bright sky, no IR return
        [0.50, 0.52, 0.55, 0.60, 50.0, 0.0, 0.80, 0.0],  # brushed metal frame
        [0.20, 0.45, 0.18, 0.02, 4.0, 0.0, 0.90, 0.0],  # plant
        [0.10, 0.55, 0.72, 0.02, 4.0, 5.0, 0.90, 0.0],  # blue mottled tablecloth (table-top scenes)
        [0.92, 0.92, 0.90, 0.03, 4.0, 5.0, 1.00, 0.0],  # white sheet (table-top scenes)
    ],
    dtype=np.float64,
)
# fmt: on
