"""Splitting a step's items over processors (rows, outputs, triangle elements).

Thesis Sect. 5.3.1: 34 rows over 6 PEs are 6, 6, 6, 6, 6, 4 ("6 elements each
except PE_6 which computes 4"), i.e. ceil(p/k) per PE with the remainder on the
last; :func:`block_split` reproduces that.  For k that do not divide p that
way (34 over 4: 9, 9, 9, 7) it stays within one block of even.
"""

from __future__ import annotations

import math


def block_split(count: int, parts: int) -> list[int]:
    """Contiguous blocks of ceil(count/parts), the remainder last (Sect. 5.3.1).

    Falls back to the most even split (sizes differ by at most 1) when the
    ceil blocks would leave a processor empty while others hold two or more.
    """
    if parts < 1:
        raise ValueError("parts must be >= 1")
    size = math.ceil(count / parts)
    blocks = []
    left = count
    for _ in range(parts):
        take = min(size, left)
        blocks.append(take)
        left -= take
    if count >= parts and 0 in blocks:
        blocks = even_split(count, parts)
    return blocks


def even_split(count: int, parts: int) -> list[int]:
    """Sizes differing by at most one, larger first: 10 over 4 -> 3, 3, 2, 2."""
    if parts < 1:
        raise ValueError("parts must be >= 1")
    base, extra = divmod(count, parts)
    return [base + (1 if i < extra else 0) for i in range(parts)]


def owners(blocks: list[int]) -> list[int]:
    """Owner (0-based part index) of each item for contiguous blocks."""
    out = []
    for part, size in enumerate(blocks):
        out.extend([part] * size)
    return out


def triangle_assignment(row_blocks: list[int]) -> tuple[list[int], list[int]]:
    """Share the upper triangle of a symmetric matrix whose rows are split in blocks.

    Element (r, c), r <= c, can be computed by the owner of row r or of row c
    using only its own PHI rows and the broadcast L (LPHI(r, c) = PHI_r L_c =
    L_r PHI_c), and P(k-1)(r, c) is held by both.  Elements inside a diagonal
    block go to its owner; those of an off-diagonal block pair go, one by one,
    to whichever of the two owners has less work so far.  The result is an
    (almost) even share with no LPHI element ever moved; what must move is the
    new P(r, c) to the other owner (the thesis's "transfer of calculated
    elements of P to other triangle").

    Returns
    -------
    load : list of int
        Triangle elements computed by each part.
    sent : list of int
        Words each part sends to keep both owners' rows of P complete.
    """
    parts = len(row_blocks)
    load = [b * (b + 1) // 2 for b in row_blocks]  # diagonal blocks: their owner's
    pairs = [(a, b) for a in range(parts) for b in range(a + 1, parts) if row_blocks[a] and row_blocks[b]]
    to_a = {}
    for a, b in pairs:  # start from an even split of each off-diagonal block
        size = row_blocks[a] * row_blocks[b]
        to_a[a, b] = size // 2
        load[a] += size // 2
        load[b] += size - size // 2
    changed = True
    while changed:  # pairwise levelling: move elements of (a, b) towards the less loaded owner
        changed = False
        for a, b in pairs:
            size = row_blocks[a] * row_blocks[b]
            x = to_a[a, b]
            new_x = min(max(x + (load[b] - load[a]) // 2, 0), size)
            if new_x != x:
                load[a] += new_x - x
                load[b] -= new_x - x
                to_a[a, b] = new_x
                changed = True
    sent = [0] * parts
    for a, b in pairs:  # each off-diagonal element's mirror goes to the other owner
        size = row_blocks[a] * row_blocks[b]
        sent[a] += to_a[a, b]
        sent[b] += size - to_a[a, b]
    return load, sent
