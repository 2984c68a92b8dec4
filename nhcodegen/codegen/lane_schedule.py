"""How the lane loops of <robot>_batch.c are cut into loops (backends/c_batch.py prints them).

A lane loop computes a function for NHC_W robots at once, every value a vector. Two things made it
slower than it had to be, and ``schedule`` removes both without changing a single operation:

- **Calls.** libmvec's sin, cos, exp, ... are calls, and across a call the compiler keeps no vector in
  a register: in one loop over the closed loop's hundreds of values it saved and reloaded every live
  one around every call. ``schedule`` gives the calls of each call depth (a call whose argument needs
  the result of another call is one deeper) a loop of their own, computing just what their arguments
  need, and puts the remaining arithmetic, where most of the work is, in a last loop without calls.
  A value one loop computes and a later one reads goes through a small array of NHC_W entries.
- **Work the same in every lane.** A sweep runs many robots along one reference: besides u_r(t) (the
  input ``ref``, shared already) their states hold the same reference pose q_r(t) (eq. 8), integrated
  in every lane. ``reference_states`` finds such entries in the closed loop itself: the states whose
  derivatives depend on nothing but these states and the reference. What depends on them and the
  reference alone (sin, cos of phi_r, v_r cos phi_r, ...) is the shared part: the generated loop computes
  it once per block, in scalar code, when all the block's lanes start from the same reference states
  (checked bit for bit at the start of the block; they then stay equal, as every lane advances them
  by the same operations), and in the lanes otherwise.

The parts are ``Program``s of their own (codegen/program.py), printed by c_printer.emit; their
temporaries keep the numbers they have in the whole function, so t19 is the same value in every loop.
Imports casadi only (through program.py).
"""

from __future__ import annotations

from dataclasses import dataclass

from nhcodegen.codegen.program import LIBM, Node, Program

# the libm operations that are calls in a lane loop (sqrt, fabs, floor, ceil and copysign are
# instructions under the batch build's flags)
CALLS = frozenset(LIBM) - {"SQRT", "FABS", "FLOOR", "CEIL", "COPYSIGN"}
_LEAF = ("INPUT", "CONST")


def reference_states(p: Program, state: int = 0, ref: int = 1) -> tuple[int, ...]:
    """The entries i of input ``state`` whose outputs (p computes the state's derivative: output i is
    entry i's) depend on nothing but such entries and the input ``ref``: the largest such set, sorted."""
    deps: list[frozenset[tuple[int, int]]] = []
    for n in p.nodes:
        if n.op == "INPUT":
            deps.append(frozenset(((n.args[0], n.args[1]),)))
        elif n.op == "CONST":
            deps.append(frozenset())
        else:
            deps.append(frozenset().union(*(deps[a] for a in n.args)))
    n_state = p.n_in[state] if len(p.n_in) > state else 0
    if p.n_out != n_state:
        return ()
    out = {j: deps[k] for j, k in p.outputs.items()}
    keep = set(range(n_state))
    while True:
        narrower = {i for i in keep
                    if all(g == ref or (g == state and e in keep) for g, e in out.get(i, frozenset()))}
        if narrower == keep:
            return tuple(sorted(keep))
        keep = narrower


@dataclass(frozen=True)
class Part:
    """One loop's share of a program: ``program`` reads the inputs of the whole and, as input group
    ``len(whole.n_in)``, the values earlier loops stored (element e: ``Schedule.stored[e]``); it writes
    the outputs of the whole that are its nodes (element j) and the values later loops read (element
    ``whole.n_out + e``). ``whole[k]``: the node of the whole that its node k is."""

    program: Program
    whole: dict[int, int]


@dataclass(frozen=True)
class Schedule:
    shared: Part | None  # what depends on the shared inputs alone (None: nothing does)
    loops: tuple[Part, ...]  # the calls of depth 1, 2, ..., then the rest
    stored: tuple[int, ...]  # the nodes of the whole that a loop stores for a later one
    number: dict[int, int]  # node of the whole -> the number of its temporary (t<number>)


def schedule(p: Program, shared_inputs: frozenset[tuple[int, int]] = frozenset()) -> Schedule:
    """The loops that compute ``p`` (see the module docstring); ``shared_inputs``: the (group, element)
    input entries that are the same in every lane when the shared part runs once."""
    nodes = p.nodes
    users: list[list[int]] = [[] for _ in nodes]
    for k, n in enumerate(nodes):
        if n.op not in _LEAF:
            for a in dict.fromkeys(n.args):
                users[a].append(k)
    uniform = [False] * len(nodes)
    depth = [0] * len(nodes)  # calls on the longest path to the node, itself included
    for k, n in enumerate(nodes):
        if n.op == "INPUT":
            uniform[k] = tuple(n.args) in shared_inputs
        elif n.op == "CONST":
            uniform[k] = True
        else:
            uniform[k] = bool(shared_inputs) and all(uniform[a] for a in n.args)
            if not uniform[k]:
                depth[k] = max((depth[a] for a in n.args), default=0) + (n.op in CALLS)
    last = max((depth[k] for k, n in enumerate(nodes) if n.op in CALLS and not uniform[k]), default=0) + 1
    loop = [0] * len(nodes)  # 0: the shared part; 1 .. last: the loops
    outputs = set(p.outputs.values())
    for k in range(len(nodes) - 1, -1, -1):
        n = nodes[k]
        if n.op in _LEAF or uniform[k]:
            continue
        if n.op in CALLS:
            loop[k] = depth[k]
        else:  # as late as its readers allow: little is live across the calls
            loop[k] = min([loop[u] for u in users[k]] + ([last] if k in outputs else []))
    ops = [k for k, n in enumerate(nodes) if n.op not in _LEAF]
    number = {k: i for i, k in enumerate(ops)}
    part_of = {k: (0 if uniform[k] else loop[k]) for k in ops}
    stored = tuple(k for k in ops if any(part_of.get(u, -1) != part_of[k] for u in users[k]))
    slot = {k: e for e, k in enumerate(stored)}
    shared_ops = [k for k in ops if part_of[k] == 0]
    parts = [_part(p, [k for k in ops if part_of[k] == i], slot, final=i == last) for i in range(1, last + 1)]
    return Schedule(_part(p, shared_ops, slot, final=False) if shared_ops else None,
                    tuple(q for q in parts if q.program.nodes or q.program.outputs), stored, number)


def _part(p: Program, members: list[int], slot: dict[int, int], final: bool) -> Part:
    """The program of ``members`` (nodes of p, in order); ``final``: it also writes the outputs of p
    that are inputs or constants."""
    group = len(p.n_in)
    mine = set(members)
    nodes: list[Node] = []
    index: dict[int, int] = {}
    whole: dict[int, int] = {}

    def node(a: int) -> int:
        hit = index.get(a)
        if hit is None:
            n = p.nodes[a]
            nodes.append(n if n.op in _LEAF else Node("INPUT", (group, slot[a])))
            hit = index[a] = len(nodes) - 1
            if n.op not in _LEAF:
                whole[hit] = a
        return hit

    for k in members:
        args = tuple(node(a) for a in p.nodes[k].args)
        nodes.append(Node(p.nodes[k].op, args, p.nodes[k].value))
        index[k] = len(nodes) - 1
        whole[index[k]] = k
    outputs = {j: node(k) for j, k in p.outputs.items() if k in mine or (final and p.nodes[k].op in _LEAF)}
    outputs.update({p.n_out + slot[k]: index[k] for k in members if k in slot})
    return Part(Program(nodes, outputs, p.n_out + len(slot), (*p.n_in, len(slot))), whole)
