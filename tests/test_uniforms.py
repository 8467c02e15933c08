"""realtime.uniforms.UniformWriter: a uniform is written when its value changes and only then, the
dictionary form included, and a forgotten one is written again."""

from realtime.uniforms import UniformWriter


class _Member:
    def __init__(self, log, name):
        self.log, self.name = log, name

    @property
    def value(self):
        raise AssertionError("the writer never reads uniforms back")

    @value.setter
    def value(self, v):
        self.log.append((self.name, v))

    def write(self, data):
        self.log.append((self.name, data))


class _Program:
    """Counts what a real moderngl program would be told: ``name in program``, ``program[name]``."""

    def __init__(self, names):
        self.log, self.names = [], set(names)

    def __contains__(self, name):
        return name in self.names

    def __getitem__(self, name):
        return _Member(self.log, name)


def test_update_writes_only_what_changed():
    prog = _Program({"a", "b", "c"})
    w = UniformWriter(prog)
    w.update({"a": 1, "b": (0.5, 0.25), "gone": 3})       # "gone": dropped by the compiler, never written
    assert prog.log == [("a", 1), ("b", (0.5, 0.25))]
    prog.log.clear()
    w.update({"a": 1, "b": (0.5, 0.25), "gone": 3})       # nothing changed: no call
    w.update({"a": 1})                                     # a subset that the program already holds
    assert prog.log == []
    w.update({"a": 1, "b": (0.5, 0.5), "c": [1.0, 2.0]})   # one changed, one new
    assert prog.log == [("b", (0.5, 0.5)), ("c", [1.0, 2.0])]


def test_forget_writes_again_and_bytes_compare_by_content():
    prog = _Program({"m", "x"})
    w = UniformWriter(prog)
    w.write("m", bytes(8))
    w.write("m", bytes(8))
    w.set("x", 2.0)
    w.forget("x")
    w.update({"x": 2.0})
    w.forget()
    w.write("m", bytes(8))
    assert prog.log == [("m", bytes(8)), ("x", 2.0), ("x", 2.0), ("m", bytes(8))]
