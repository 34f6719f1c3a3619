"""Which slot of a multi-can tool each stroke's can is sprayed from: paging under the painting order.

A tool holding several cans is a cache of the rack. At a change of can, a can already loaded
costs a slot switch; one that is not costs a swap from the rack, which takes a loaded can out.
Every change is one or the other, so for a given order the cheapest schedule is the one with the
fewest swaps, and that is Belady's rule: take out the loaded can whose next use lies furthest
ahead (a can no later stroke needs, first). The slots are filled before the job starts, like the
one can of a one-can tool, so a can that goes into a slot still empty costs only the switch to it.
Whatever the order, each can beyond the slots' number must come in once: ``fewest_swaps``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SlotSchedule:
    """Per painting position the slot sprayed from and what happens before it: 'load' (the can
    goes into an empty slot: before the job), 'swap' (a can comes from the rack), 'switch' (another
    loaded slot is selected) or '' (the same slot as before)."""

    slot: np.ndarray
    event: tuple[str, ...]

    @property
    def swaps(self) -> int:
        return self.event.count("swap")

    @property
    def switches(self) -> int:
        """Changes of can served by a loaded slot (filling an empty slot included)."""
        return sum(e == "switch" or (e == "load" and k > 0) for k, e in enumerate(self.event))


def next_uses(cans: np.ndarray) -> np.ndarray:
    """For each position, the next position with the same can (len: none)."""
    out = np.full(len(cans), len(cans), dtype=np.int64)
    seen: dict[int, int] = {}
    for k in range(len(cans) - 1, -1, -1):
        c = int(cans[k])
        out[k] = seen.get(c, len(cans))
        seen[c] = k
    return out


def page_slots(cans, slots: int) -> SlotSchedule:
    """The fewest-swaps slot schedule for cans painted in this order (ties: the lowest slot)."""
    cans = np.asarray(cans, dtype=np.int64)
    after = next_uses(cans)
    content = [-1] * slots           # the can in each slot (-1: empty)
    next_use = [0] * slots           # the position that can is next needed at
    slot_of = np.zeros(len(cans), dtype=np.int64)
    events = []
    here = -1
    for k, c in enumerate(cans.tolist()):
        if here >= 0 and content[here] == c:
            event = ""
        elif c in content:
            here, event = content.index(c), "switch"
        elif -1 in content:
            here, event = content.index(-1), "load"
        else:
            here = max(range(slots), key=lambda s: (next_use[s], -s))
            event = "swap"
        content[here], next_use[here] = c, int(after[k])
        slot_of[k] = here
        events.append(event)
    return SlotSchedule(slot_of, tuple(events))


def fewest_swaps(cans, slots: int) -> int:
    """Swaps any painting order needs: every can past the slots' number comes in from the rack once."""
    return max(0, len(set(np.asarray(cans).tolist())) - slots)


def schedule_of(cans, slot) -> SlotSchedule:
    """The events a given slot assignment (a plan's) implies, for cans painted in this order."""
    cans, slot = np.asarray(cans, dtype=np.int64), np.asarray(slot, dtype=np.int64)
    content: dict[int, int] = {}
    events = []
    for k, (c, s) in enumerate(zip(cans.tolist(), slot.tolist())):
        if k and slot[k - 1] == s and content.get(s) == c:
            events.append("")
        elif s not in content:
            events.append("load")
        elif content[s] != c:
            events.append("swap")
        else:
            events.append("switch")
        content[s] = c
    return SlotSchedule(slot, tuple(events))


def plan_schedule(plan_slot, cans, slots: int) -> SlotSchedule | None:
    """The schedule of a plan's cans (in painting order) on a tool of ``slots``: the plan's own
    slots where it has them for this tool, else paged here; None for a one-can tool."""
    if slots <= 1:
        return None
    if plan_slot is not None and (len(plan_slot) == 0 or int(np.max(plan_slot)) < slots):
        return schedule_of(cans, plan_slot)
    return page_slots(cans, slots)


def schedule_cost(cans, slots: int, swap_s: float, switch_s: float) -> float:
    """Seconds the fewest-swaps schedule of these cans spends changing them."""
    schedule = page_slots(cans, slots)
    return schedule.swaps * swap_s + schedule.switches * switch_s


def fewer_swaps(run_cans: list[int], before: np.ndarray, slots: int, swap_s: float, switch_s: float) -> list[int]:
    """The runs of one can each (in painting order) reordered where that saves change time on a
    tool of ``slots``: a run moves past neighbours none of which must stay on its side of it
    (``before[i, j]``: run i must be painted before run j), the best such move first, until none
    saves time. Returns the new order of the runs."""
    order = list(range(len(run_cans)))
    best = schedule_cost([run_cans[r] for r in order], slots, swap_s, switch_s)
    improved = True
    while improved:
        improved = False
        choice = None
        for j in range(len(order)):
            moving = order[j]
            for step in (-1, 1):                       # earlier, then later
                k = j + step
                while 0 <= k < len(order) and not (before[order[k], moving] if step < 0 else before[moving, order[k]]):
                    trial = order[:j] + order[j + 1:]
                    trial.insert(k if step < 0 else k, moving)
                    cost = schedule_cost([run_cans[r] for r in trial], slots, swap_s, switch_s)
                    if cost < best - 1e-9 and (choice is None or cost < choice[0] - 1e-9):
                        choice = (cost, trial)
                    k += step
        if choice is not None:
            best, order = choice
            improved = True
    return order
