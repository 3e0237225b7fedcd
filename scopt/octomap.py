"""OctoMap octrees (the binary stream of `OcTree::writeBinaryData`, as an
`octomap_msgs/Octomap` carries it) decoded into occupied cells, and obstacles of them.

The stream is the tree depth first: each inner node is two bytes holding two bits per child
(children 0-3 in the first byte, 4-7 in the second, child i at bits 2i and 2i+1 of its
byte): bit 2i+1 alone an occupied leaf, bit 2i alone a free leaf, both an inner node (whose
own two bytes follow, children in index order), neither unknown. Child i is the half of its
parent's cube at +x when i & 1, +y when i & 2, +z when i & 4. The root is a cube of
2^16 cells centred on the origin. Lengths are meters.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import ModelError
from .point_cloud import RESOLUTION_RANGE, boxes_to_obstacles, merge_cells, rigid_pose

#: depth of an OctoMap tree: leaves at depth 16 are cells of the resolution
TREE_DEPTH = 16
#: most finest-level cells the occupied leaves of one tree may expand to
MAX_CELLS = 5_000_000

_CHILD_OFFSET = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=np.int64)


def decode_octree(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Occupied leaves of a binary OctoMap stream: their lowest cell (L, 3) (integer cell
    indices, cell i spanning [i r, (i + 1) r)) and their side in cells (L,). ModelError for
    a stream that ends early, nests beyond depth 16 or has bytes left over."""
    data = bytes(data)
    lows, sizes = [], []
    half = 1 << (TREE_DEPTH - 1)
    stack = [(np.full(3, -half, dtype=np.int64), 1 << TREE_DEPTH)]  # (lowest cell, side in cells) of inner nodes
    pos = 0
    if not data:
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    while stack:
        low, side = stack.pop()
        if pos + 2 > len(data):
            raise ModelError(f"octree data ends at byte {len(data)} inside a node (truncated)")
        bits = data[pos] | (data[pos + 1] << 8)
        pos += 2
        child = side // 2
        inner = []
        for i in range(8):
            code = (bits >> (2 * i)) & 3
            if code == 0b10:  # bit 2i + 1: occupied leaf
                lows.append(low + child * _CHILD_OFFSET[i])
                sizes.append(child)
            elif code == 0b11:
                if child == 1:
                    raise ModelError("octree data nests deeper than 16 levels (not an OctoMap OcTree stream)")
                inner.append((low + child * _CHILD_OFFSET[i], child))
        stack.extend(reversed(inner))  # child 0's subtree comes first in the stream
    if pos != len(data):
        raise ModelError(f"octree data has {len(data) - pos} bytes after its last node")
    if not lows:
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    return np.array(lows, dtype=np.int64), np.array(sizes, dtype=np.int64)


def encode_octree(cells: np.ndarray) -> bytes:
    """The binary OctoMap stream of a tree whose occupied leaves are these cells (K, 3)
    (integer indices in [-2^15, 2^15)) at the finest depth; nothing else is known."""
    cells = np.unique(np.asarray(cells, dtype=np.int64).reshape(-1, 3), axis=0)
    half = 1 << (TREE_DEPTH - 1)
    if len(cells) and (cells.min() < -half or cells.max() >= half):
        raise ModelError(f"octree cells must lie in [{-half}, {half}), the tree's extent")
    out = bytearray()

    def node(members: np.ndarray, low: np.ndarray, side: int) -> None:
        child = side // 2
        which = ((members - low) // child)  # (K, 3) of 0/1
        index = which[:, 0] + 2 * which[:, 1] + 4 * which[:, 2]
        bits, inner = 0, []
        for i in range(8):
            sub = members[index == i]
            if not len(sub):
                continue
            if child == 1:
                bits |= 0b10 << (2 * i)
            else:
                bits |= 0b11 << (2 * i)
                inner.append((sub, low + child * _CHILD_OFFSET[i]))
        out.extend((bits & 0xFF, bits >> 8))
        for sub, sub_low in inner:
            node(sub, sub_low, child)

    if len(cells):
        node(cells, np.full(3, -half, dtype=np.int64), 1 << TREE_DEPTH)
    return bytes(out)


def leaves_to_cells(lows: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """The finest cells (K, 3) of occupied leaves (lowest cell (L, 3), side in cells (L,))."""
    total = int(np.sum(np.asarray(sizes, dtype=np.int64) ** 3)) if len(sizes) else 0
    if total > MAX_CELLS:
        raise ModelError(f"the octree's occupied leaves cover {total} cells; at most {MAX_CELLS} are taken")
    parts = []
    for side in np.unique(sizes).tolist():
        g = np.stack(np.meshgrid(*[np.arange(side)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
        parts.append((lows[sizes == side][:, None, :] + g[None]).reshape(-1, 3))
    return np.concatenate(parts) if parts else np.zeros((0, 3), np.int64)


@dataclass(frozen=True, eq=False)
class OctreeObstacle:
    """The occupied cells of an OctoMap tree as an obstacle: `data` the binary stream,
    `resolution` its leaf size (m), `pose` (4, 4) of the tree's frame in the world. Each
    occupied cell is a solid cube of the resolution; a `CollisionWorld` expands the tree into
    merged boxes, named "<name>/<k>"."""

    name: str
    data: bytes
    resolution: float
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    _boxes: list = field(default_factory=list, repr=False)

    def __post_init__(self):
        r = float(self.resolution)
        if not RESOLUTION_RANGE[0] <= r <= RESOLUTION_RANGE[1]:
            raise ModelError(f"octree {self.name!r}: resolution = {self.resolution!r}: expected "
                             f"{RESOLUTION_RANGE[0]:g} to {RESOLUTION_RANGE[1]:g} m")
        object.__setattr__(self, "resolution", r)
        object.__setattr__(self, "pose", rigid_pose(self.pose, f"octree {self.name!r}: pose"))

    def boxes(self) -> np.ndarray:
        """Merged boxes (B, 2, 3) of the occupied cells, lowest and highest corner, m, tree frame."""
        if not self._boxes:
            lo, hi = merge_cells(leaves_to_cells(*decode_octree(self.data)))
            self._boxes.append(np.stack([lo, hi], axis=1) * self.resolution)
        return self._boxes[0]

    def as_obstacles(self) -> list:
        """The tree as `Obstacle`s: one `Box` per merged box, placed by `pose`."""
        return boxes_to_obstacles(self.name, self.boxes(), self.pose)
