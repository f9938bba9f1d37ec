"""A plain, one-world, pure-Python reading of the Craft rules (docs/spec.md §2), for tests only.

Written straight from docs/spec.md, independently of ``ltl_torchrl.envs.world``: dicts and loops,
no tensors. The batched env must agree with it on every step.
"""

from __future__ import annotations

from ltl_torchrl.ltl.symbols import ACTIONS, BASE_ATOMS, ITEMS, LANDMARKS

SIZE = 7
MOVE = {"down": (1, 0), "up": (-1, 0), "left": (0, -1), "right": (0, 1)}


class ReferenceWorld:
    def __init__(self, objects: dict[str, tuple[int, int]], agent, facing: str):
        self.objects = {tuple(pos): name for name, pos in objects.items()}  # cell -> name
        self.agent = tuple(agent)
        self.facing = facing
        self.inventory = {item: 0 for item in ITEMS}
        self.t = 0
        self.distance = self._distances()
        # true at step 0 for the kinds present (docs/design.md)
        self.closer = {x: self.distance[x] < 2 * SIZE for x in BASE_ATOMS}
        self.seen: dict[tuple[int, int], int] = {}  # cell -> window channel when last in view
        self._look()

    def _look(self) -> None:
        for i, row in enumerate(self.window()):
            for j, channel in enumerate(row):
                self.seen[(self.agent[0] - 2 + i, self.agent[1] - 2 + j)] = channel

    def memory(self) -> list:
        """``[13][13]`` channel last seen at each cell around the robot (-1: never seen)."""
        return [[self.seen.get((self.agent[0] + i, self.agent[1] + j), -1)
                 for j in range(-SIZE + 1, SIZE)] for i in range(-SIZE + 1, SIZE)]

    @staticmethod
    def inside(cell) -> bool:
        return 0 <= cell[0] < SIZE and 0 <= cell[1] < SIZE

    def faced(self):
        dr, dc = MOVE[self.facing]
        return self.agent[0] + dr, self.agent[1] + dc

    def _distances(self) -> dict[str, int]:
        out = {}
        for x in BASE_ATOMS:
            if x in ITEMS and self.inventory[x] > 0:
                out[x] = 0
                continue
            ds = [
                abs(r - self.agent[0]) + abs(c - self.agent[1])
                for (r, c), name in self.objects.items()
                if name == x
            ]
            out[x] = min(ds) if ds else 2 * SIZE  # absent: width + height
        return out

    def step(self, action: int) -> None:
        name = ACTIONS[action]
        inventory_before = dict(self.inventory)
        if name == "use":
            cell = self.faced()
            obj = self.objects.get(cell)
            if obj in ITEMS:
                self.inventory[obj] += 1
                del self.objects[cell]
        else:
            self.facing = name
            dr, dc = MOVE[name]
            target = (self.agent[0] + dr, self.agent[1] + dc)
            if self.inside(target) and target not in self.objects:
                self.agent = target
        self.t += 1
        self._look()
        distance = self._distances()
        inventory_changed = self.inventory != inventory_before
        faced_obj = self.objects.get(self.faced())
        closer = {}
        for x in BASE_ATOMS:
            went_down = distance[x] < self.distance[x]
            same = distance[x] == self.distance[x]
            closer[x] = (
                went_down
                or (same and inventory_changed and self.closer[x])
                or (same and faced_obj == x)
            )
        self.distance, self.closer = distance, closer

    def propositions(self) -> list[bool]:
        held = [self.inventory[x] > 0 for x in ITEMS]
        around = {
            self.objects.get((self.agent[0] + dr, self.agent[1] + dc))
            for dr in (-1, 0, 1)
            for dc in (-1, 0, 1)
            if (dr, dc) != (0, 0)
        }
        near = [x in around for x in LANDMARKS]
        return held + near + [self.closer[x] for x in BASE_ATOMS]

    def window(self) -> list:
        """``[5][5]`` channel of each cell of the view: 0 empty, 1..6 objects, 7 off-map."""
        out = []
        for i in range(5):
            row = []
            for j in range(5):
                cell = (self.agent[0] - 2 + i, self.agent[1] - 2 + j)
                if not self.inside(cell):
                    row.append(7)
                elif cell in self.objects:
                    row.append(1 + BASE_ATOMS.index(self.objects[cell]))
                else:
                    row.append(0)
            out.append(row)
        return out

    def grid(self) -> list:
        g = [[0] * SIZE for _ in range(SIZE)]
        for (r, c), name in self.objects.items():
            g[r][c] = 1 + BASE_ATOMS.index(name)
        return g
