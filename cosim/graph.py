"""Dependency graphs of a system: algebraic loops and the Gauss-Seidel order.

Two graphs are built from the connections that carry no explicit delay:

- the *variable graph*: nodes ``component.variable``; an edge for each connection
  (source output -> target input) and for each direct feedthrough inside an FMU
  (input -> output, from the ModelStructure). A cycle in it is an algebraic loop:
  validation refuses it under Gauss-Seidel and lets Jacobi step it, since Jacobi reads
  every connection at the previous communication point.
- the *component graph*: an edge A -> B for each connection A.y -> B.u whose input u
  feeds through to some output of B. Gauss-Seidel steps components in a topological
  order of it, so that a component with feedthrough sees the fresh outputs of its
  sources. Ties keep the declaration order.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence


def strongly_connected(nodes: Sequence[str], edges: Mapping[str, Sequence[str]]) -> list[list[str]]:
    """Tarjan's algorithm, iterative; returns the components in reverse topological order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    result: list[list[str]] = []
    counter = 0
    for root in nodes:
        if root in index:
            continue
        work = [(root, iter(edges.get(root, ())))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, it = work[-1]
            advanced = False
            for nxt in it:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter
                    counter += 1
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(edges.get(nxt, ()))))
                    advanced = True
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == node:
                        break
                result.append(comp)
    return result


def find_cycle(members: Iterable[str], edges: Mapping[str, Sequence[str]]) -> list[str]:
    """Return one cycle ``[a, b, ..., a]`` inside a strongly connected set of nodes."""
    members = set(members)
    start = min(members)
    path, seen = [start], {start: 0}
    node = start
    while True:
        node = next(n for n in edges.get(node, ()) if n in members)
        if node in seen:
            return [*path[seen[node] :], node]
        seen[node] = len(path)
        path.append(node)


def algebraic_loops(nodes: Sequence[str], edges: Mapping[str, Sequence[str]]) -> list[list[str]]:
    """Return one named cycle per algebraic loop of the variable graph."""
    loops = []
    for comp in strongly_connected(nodes, edges):
        if len(comp) > 1 or comp[0] in edges.get(comp[0], ()):
            loops.append(find_cycle(comp, edges))
    return loops


def stable_topological_order(nodes: Sequence[str], edges: Mapping[str, Iterable[str]]) -> list[str]:
    """Kahn's algorithm preferring declaration order; a cycle is broken at the earliest node."""
    position = {n: i for i, n in enumerate(nodes)}
    indegree = dict.fromkeys(nodes, 0)
    for src in nodes:
        for dst in set(edges.get(src, ())):
            if dst != src:
                indegree[dst] += 1
    order: list[str] = []
    remaining = set(nodes)
    while remaining:
        ready = [n for n in remaining if indegree[n] == 0]
        node = min(ready or remaining, key=position.__getitem__)
        order.append(node)
        remaining.discard(node)
        for dst in set(edges.get(node, ())):
            if dst in remaining and dst != node:
                indegree[dst] -= 1
    return order
