"""Class-name lists of the three label sets the field uses (index = dataset id).

These are dataset facts (ScanNet/NYU40, Matterport3D mpcat40 as used by PROX-E/PSI and
DIMOS, and Replica's semantic classes); names are written with underscores/hyphens as the
datasets spell them.
"""

NYU40 = (
    "void", "wall", "floor", "cabinet", "bed", "chair", "sofa", "table", "door", "window",
    "bookshelf", "picture", "counter", "blinds", "desk", "shelves", "curtain", "dresser",
    "pillow", "mirror", "floor_mat", "clothes", "ceiling", "books", "refrigerator",
    "television", "paper", "towel", "shower_curtain", "box", "whiteboard", "person",
    "nightstand", "toilet", "sink", "lamp", "bathtub", "bag", "other_structure",
    "other_furniture", "other_prop",
)

MPCAT40 = (
    "void", "wall", "floor", "chair", "door", "table", "picture", "cabinet", "cushion",
    "window", "sofa", "bed", "curtain", "chest_of_drawers", "plant", "sink", "stairs",
    "ceiling", "toilet", "stool", "towel", "mirror", "tv_monitor", "shower", "column",
    "bathtub", "counter", "fireplace", "lighting", "beam", "railing", "shelving", "blinds",
    "gym_equipment", "seating", "board_panel", "furniture", "appliances", "clothes",
    "objects", "misc", "unlabeled",
)

REPLICA = (
    "void", "backpack", "base-cabinet", "basket", "bathtub", "beam", "beanbag", "bed",
    "bench", "bike", "bin", "blanket", "blinds", "book", "bottle", "box", "bowl", "camera",
    "cabinet", "candle", "chair", "chopping-board", "clock", "cloth", "clothing", "coaster",
    "comforter", "computer-keyboard", "cup", "cushion", "curtain", "ceiling", "cooktop",
    "countertop", "desk", "desk-organizer", "desktop-computer", "door", "exercise-ball",
    "faucet", "floor", "handbag", "hair-dryer", "handrail", "indoor-plant", "knife-block",
    "kitchen-utensil", "lamp", "laptop", "major-appliance", "mat", "microwave", "monitor",
    "mouse", "nightstand", "pan", "panel", "paper-towel", "phone", "picture", "pillar",
    "pillow", "pipe", "plant-stand", "plate", "pot", "rack", "refrigerator",
    "remote-control", "scarf", "sculpture", "shelf", "shoe", "shower-stall", "sink",
    "small-appliance", "sofa", "stair", "stool", "switch", "table", "table-runner",
    "tablet", "tissue-paper", "toilet", "toothbrush", "towel", "tv-screen", "tv-stand",
    "umbrella", "utensil-holder", "vase", "vent", "wall", "wall-cabinet", "wall-plug",
    "wardrobe", "window", "rug", "logo", "bag", "set-of-clothing",
)
