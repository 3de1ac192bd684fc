"""C of a CasADi SX function in which a choice computes only the side it takes.

CasADi traces the estimator's Python into one expression graph (`casadi.Function` of `SX`), and its
`CodeGenerator` writes that graph as straight-line C: a choice `if_else(c, a, b)` becomes
`(c?a:0)+(!c?b:0)`, so the C computes both sides of every choice, and every operation that feeds only
one side, at every step. This module writes the same graph, operation for operation, as C in which
each operation runs only when a choice needs its value:

1. the graph is read from the function's algorithm (`instruction_id`, `_input`, `_output`,
   `_constant`) into single-assignment form, one variable per operation;
2. each choice `(c?a:0)+(!c?b:0)` is recognised and written `c ? a : b` (bit for bit what the sum
   gives: a + -0.0 is a, signs of zero and NaN included);
3. each operation gets its guard, the conditions under which a result needs it: a result always (a
   result that is a choice: each side under its condition, stored inside an `if`);
   an operand of an operation, that operation's guard; the side a of a choice on c, the choice's guard
   and c (b: and not c). An operation with several users gets what all their guards share (it may run
   more often than strictly needed, never less);
4. the operations are ordered so that those of one guard follow each other (in an order of their
   dependencies) and written inside nested `if`s of their guard's conditions, outermost first.

The operations and their C are CasADi's (`+ - * /`, comparisons as 0/1, `fabs`, `sqrt`, `sin`, `cos`,
`exp`, `pow`): the values are those of CasADi's own C. An operation this module does not know stops the
build with its name.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass


class UnsupportedOperation(ValueError):
    pass


def _operators(casadi) -> dict:
    """CasADi operation code -> (number of operands, C format)."""
    table = {"ADD": (2, "{0}+{1}"), "SUB": (2, "{0}-{1}"), "MUL": (2, "{0}*{1}"), "DIV": (2, "{0}/{1}"),
             "NEG": (1, "-{0}"), "LT": (2, "{0}<{1}"), "LE": (2, "{0}<={1}"), "EQ": (2, "{0}=={1}"),
             "NE": (2, "{0}!={1}"), "AND": (2, "{0}&&{1}"), "OR": (2, "{0}||{1}"), "NOT": (1, "!{0}"),
             "FABS": (1, "fabs({0})"), "SQRT": (1, "sqrt({0})"), "SIN": (1, "sin({0})"), "COS": (1, "cos({0})"),
             "EXP": (1, "exp({0})"), "POW": (2, "pow({0},{1})"), "SQ": (1, "{0}*{0}"), "TWICE": (1, "{0}+{0}"),
             "INV": (1, "1./{0}"), "IF_ELSE_ZERO": (2, "{0}?{1}:-0.0")}
    return {getattr(casadi, f"OP_{name}"): entry for name, entry in table.items()}


@dataclass
class _Node:
    op: int
    operands: tuple = ()
    constant: float = 0.0
    source: tuple = ()  # OP_INPUT: (argument, element)
    choice: tuple = ()  # a recognised choice: (condition, if_true, if_false)


def _literal(value: float) -> str:
    if value != value:
        return "NAN"
    if value in (float("inf"), float("-inf")):
        return "INFINITY" if value > 0 else "-INFINITY"
    text = f"{value!r}" if value.is_integer() and abs(value) < 1e15 else value.hex()  # exact either way
    return f"({text})" if text.startswith("-") else text


class _Graph:
    """A CasADi SX function in single-assignment form: `nodes`, and `stores` [(guard, result, element, node)]:
    element `element` of result `result` is `node` where each (condition, holds) of `guard` does."""

    def __init__(self, function, casadi):
        self.casadi = casadi
        self.nodes: list[_Node] = []
        self.outputs: list[tuple[int, int, int]] = []
        slot = {}  # CasADi's work index -> the node it holds
        for k in range(function.n_instructions()):
            op, inputs, outputs = function.instruction_id(k), function.instruction_input(k), function.instruction_output(k)
            if op == casadi.OP_OUTPUT:
                self.outputs.append((outputs[0], outputs[1], slot[inputs[0]]))
                continue
            if op == casadi.OP_INPUT:
                node = _Node(op, source=(inputs[0], inputs[1]))
            elif op == casadi.OP_CONST:
                node = _Node(op, constant=float(function.instruction_constant(k)))
            else:
                node = _Node(op, tuple(slot[i] for i in inputs))
            slot[outputs[0]] = len(self.nodes)
            self.nodes.append(node)
        self._recognise_choices()
        self.stores = self._guarded_stores()

    def _recognise_choices(self):
        """(c?a:0)+(!c?b:0) -> c ? a : b."""
        ca = self.casadi
        for node in self.nodes:
            if node.op != ca.OP_ADD:
                continue
            first, second = (self.nodes[i] for i in node.operands)
            if first.op != ca.OP_IF_ELSE_ZERO or second.op != ca.OP_IF_ELSE_ZERO:
                continue
            negated = self.nodes[second.operands[0]]
            if negated.op == ca.OP_NOT and negated.operands[0] == first.operands[0]:
                node.choice = (first.operands[0], first.operands[1], second.operands[1])

    def _guarded_stores(self) -> list:
        """A result that is a choice used by nothing else is stored under an `if` of its condition (its sides
        likewise), not computed as a value first."""
        uses = [0] * len(self.nodes)
        for node in self.nodes:
            for operand in self.operands(node):
                uses[operand] += 1
        for _, _, index in self.outputs:
            uses[index] += 1
        stores, self.store_conditions = [], []  # [(guard, condition)]: a condition tested before stores

        def store(guard, result, element, index):
            node = self.nodes[index]
            if node.choice and uses[index] == 1:
                c, a, b = node.choice
                self.store_conditions.append((guard, c))
                store(guard | {(c, True)}, result, element, a)
                store(guard | {(c, False)}, result, element, b)
            else:
                stores.append((guard, result, element, index))
        for result, element, index in self.outputs:
            store(frozenset(), result, element, index)
        return stores

    def operands(self, node: _Node) -> tuple:
        return node.choice or node.operands

    def guards(self) -> list:
        """Each node's guard: a frozenset of (condition node, holds) that must all be true for its value to be
        needed, None for a node no output needs."""
        ca = self.casadi
        guard: list = [None] * len(self.nodes)
        for store_guard, index in [(g, i) for g, _, _, i in self.stores] + self.store_conditions:
            guard[index] = store_guard if guard[index] is None else guard[index] & store_guard

        def need(index, condition):
            guard[index] = condition if guard[index] is None else guard[index] & condition

        for index in range(len(self.nodes) - 1, -1, -1):
            g = guard[index]
            if g is None:
                continue
            node = self.nodes[index]
            if node.choice:
                c, a, b = node.choice
                need(c, g)
                need(a, g | {(c, True)})
                need(b, g | {(c, False)})
            elif node.op == ca.OP_IF_ELSE_ZERO:
                c, a = node.operands
                need(c, g)
                need(a, g | {(c, True)})
            else:
                for operand in node.operands:
                    need(operand, g)
        return [self._as_condition(g) for g in guard]

    def _as_condition(self, guard):
        """A guard with each !c written as (c, not holds)."""
        if not guard:
            return guard
        plain = set()
        for c, holds in guard:
            while self.nodes[c].op == self.casadi.OP_NOT:
                c, holds = self.nodes[c].operands[0], not holds
            plain.add((c, holds))
        return frozenset(plain)


def _nesting_of(guard, guards: list) -> tuple:
    """A guard as a tuple of its conditions, outermost first: a condition's own guard is a subset of the
    guard it stands in (see `_Graph.guards`), so fewer conditions of its own come first."""
    def depth(literal):
        own = guards[literal[0]]
        return (len(own) if own else 0, literal[0], literal[1])
    return tuple(sorted(guard, key=depth))


def _nesting(guards: list) -> list:
    return [None if g is None else _nesting_of(g, guards) for g in guards]


def _schedule(graph: _Graph, paths: list) -> list[int]:
    """The needed nodes in an order of their dependencies (operands and the conditions of their guard) in which nodes of one guard follow each other:
    among the nodes ready, one of the guard now open, else one that opens a deeper guard, else the one
    whose guard shares most with it (lowest index first)."""
    needed = [i for i, p in enumerate(paths) if p is not None]
    waiting = {i: 0 for i in needed}
    users: dict[int, list[int]] = {i: [] for i in needed}
    for i in needed:  # a node waits for its operands and for the conditions of its guard
        for operand in set(graph.operands(graph.nodes[i])) | {c for c, _ in paths[i]}:
            waiting[i] += 1
            users[operand].append(i)
    ready: dict[tuple, list] = {}
    for i in needed:
        if waiting[i] == 0:
            heapq.heappush(ready.setdefault(paths[i], []), i)
    order, current = [], ()
    while ready:
        if current in ready:
            path = current
        else:
            def shared(p):
                n = 0
                while n < min(len(p), len(current)) and p[n] == current[n]:
                    n += 1
                deeper = n == len(current)
                return (deeper, n, -ready[p][0])
            path = max(ready, key=shared)
        i = heapq.heappop(ready[path])
        if not ready[path]:
            del ready[path]
        order.append(i)
        current = path
        for user in users[i]:
            waiting[user] -= 1
            if waiting[user] == 0:
                heapq.heappush(ready.setdefault(paths[user], []), user)
    return order


def _nested(items: list, value) -> list[str]:
    """C lines of `items` [(guard as a tuple of (condition, holds), statement)] in their order, each inside
    the `if`s of its guard: an `if` stays open while the next items share it."""
    lines, open_ = [], []
    for path, statement in items:
        shared = 0
        while shared < min(len(open_), len(path)) and open_[shared] == path[shared]:
            shared += 1
        while len(open_) > shared:
            open_.pop()
            lines.append("  " * (len(open_) + 1) + "}")
        for condition, holds in path[shared:]:
            lines.append("  " * (len(open_) + 1) + f"if ({'' if holds else '!'}{value(condition)}) {{")
            open_.append((condition, holds))
        lines.append("  " * (len(open_) + 1) + statement)
    while open_:
        open_.pop()
        lines.append("  " * (len(open_) + 1) + "}")
    return lines


def function_c(function, casadi, name: str) -> str:
    """`int name(const double **arg, double **res)`: `function`'s results into `res` (each result a
    pointer to its elements, none NULL) from `arg` (each argument a pointer to its elements). The results
    are written after every argument is read, so a result may be an argument's array."""
    graph = _Graph(function, casadi)
    operators = _operators(casadi)
    guards = graph.guards()
    paths = _nesting(guards)
    order = _schedule(graph, paths)

    def value(index: int) -> str:
        node = graph.nodes[index]
        if node.op == casadi.OP_CONST:
            return _literal(node.constant)
        if node.op == casadi.OP_INPUT:
            return f"arg[{node.source[0]}][{node.source[1]}]"
        return f"v{index}"

    computed = []
    for index in order:
        node = graph.nodes[index]
        if node.op in (casadi.OP_CONST, casadi.OP_INPUT):
            continue
        if node.choice:
            c, a, b = node.choice
            expression = f"{value(c)} ? {value(a)} : {value(b)}"
        else:
            if node.op not in operators:
                names = {getattr(casadi, n): n for n in dir(casadi) if n.startswith("OP_")}
                raise UnsupportedOperation(f"{name}: CasADi operation {names.get(node.op, node.op)}")
            count, template = operators[node.op]
            expression = template.format(*[value(o) for o in node.operands[:count]])
        computed.append((paths[index], f"v{index} = {expression};"))
    stores = sorted((_nesting_of(graph._as_condition(guard), guards), result, element, index)
                    for guard, result, element, index in graph.stores)
    stored = [(path, f"res[{result}][{element}] = {value(index)};") for path, result, element, index in stores]
    declared = [statement.split(" ", 1)[0] for _, statement in computed]
    declarations = [f"  double {', '.join(declared[k:k + 12])};" for k in range(0, len(declared), 12)]
    return "\n".join([f"int {name}(const double **arg, double **res)", "{", *declarations,
                      *_nested(computed + stored, value), "  return 0;", "}", ""])
