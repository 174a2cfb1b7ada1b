"""A dependency-free reader and numpy evaluator for the small ONNX graphs this trainer exports.

Why: this machine has no onnxruntime and the trainer must not need the onnx package, yet an
export is only trustworthy once the file itself (not the torch module it came from) has been
run. The reader walks the protobuf wire format (as onnx_shape.hpp of the feasibility study does
in C++); the evaluator implements exactly the operators OpenCV 4.6's dnn was checked to import
for this network (OPS), in float64, and refuses anything else, so an operator that would surprise
the firmware fails the export instead of the robot.
"""
import struct

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

OPS = ("Conv", "Relu", "Tanh", "MaxPool", "Flatten", "Gemm", "Mul", "Add")
_NP_TYPES = {1: np.float32, 6: np.int32, 7: np.int64, 11: np.float64}


class OnnxError(ValueError):
    pass


def _varint(buf, p):
    v, s = 0, 0
    while True:
        if p >= len(buf):
            raise OnnxError("truncated varint")
        b = buf[p]
        p += 1
        v |= (b & 0x7F) << s
        if not b & 0x80:
            return v, p
        s += 7
        if s > 63:
            raise OnnxError("varint longer than 10 bytes")


def _fields(buf):
    """(field number, wire type, value) for each field of one message; value is an int for
    varints, bytes for length-delimited and fixed-size fields."""
    p = 0
    while p < len(buf):
        key, p = _varint(buf, p)
        num, wt = key >> 3, key & 7
        if wt == 0:
            v, p = _varint(buf, p)
        elif wt == 1:
            v, p = buf[p:p + 8], p + 8
        elif wt == 5:
            v, p = buf[p:p + 4], p + 4
        elif wt == 2:
            n, p = _varint(buf, p)
            v, p = buf[p:p + n], p + n
        else:
            raise OnnxError(f"wire type {wt} (groups are not used by ONNX)")
        if p > len(buf):
            raise OnnxError("field runs past the end of its message")
        yield num, wt, v


def _int64(v):
    return v - (1 << 64) if v >= 1 << 63 else v


def _ints(wt, v):
    """A repeated int64 field element: packed (bytes) or one varint."""
    if wt == 0:
        return [_int64(v)]
    out, p = [], 0
    while p < len(v):
        x, p = _varint(v, p)
        out.append(_int64(x))
    return out


def _tensor(buf):
    dims, dtype, raw, name, floats, int64s = [], 1, None, "", [], []
    for num, wt, v in _fields(buf):
        if num == 1:
            dims += _ints(wt, v)
        elif num == 2:
            dtype = v
        elif num == 4:
            floats += list(struct.unpack(f"<{len(v) // 4}f", v)) if wt == 2 else [
                struct.unpack("<f", v)[0]]
        elif num == 7:
            int64s += _ints(wt, v)
        elif num == 8:
            name = v.decode()
        elif num == 9:
            raw = v
    if dtype not in _NP_TYPES:
        raise OnnxError(f"tensor {name!r}: unsupported data type {dtype}")
    if raw is not None:
        arr = np.frombuffer(raw, dtype=np.dtype(_NP_TYPES[dtype]).newbyteorder("<"))
    else:
        arr = np.array(floats if dtype in (1, 11) else int64s, dtype=_NP_TYPES[dtype])
    return name, arr.reshape(dims)


def _attribute(buf):
    name, val = "", None
    ints, floats = [], []
    for num, wt, v in _fields(buf):
        if num == 1:
            name = v.decode()
        elif num == 2:
            val = struct.unpack("<f", v)[0]
        elif num == 3:
            val = _int64(v)
        elif num == 4:
            val = v.decode()
        elif num == 5:
            val = _tensor(v)[1]
        elif num == 7:
            floats += list(struct.unpack(f"<{len(v) // 4}f", v)) if wt == 2 else [
                struct.unpack("<f", v)[0]]
        elif num == 8:
            ints += _ints(wt, v)
    if ints:
        val = ints
    elif floats:
        val = floats
    return name, val


def _value_info(buf):
    name, dims = "", []
    for num, _, v in _fields(buf):
        if num == 1:
            name = v.decode()
        elif num == 2:
            for n2, _, tt in _fields(v):
                if n2 != 1:
                    continue
                for n3, _, shape in _fields(tt):
                    if n3 != 2:
                        continue
                    for n4, _, dim in _fields(shape):
                        if n4 != 1:
                            continue
                        d = None  # symbolic (e.g. the dynamic batch "N")
                        for n5, _, dv in _fields(dim):
                            if n5 == 1:
                                d = _int64(dv)
                            elif n5 == 2:
                                d = dv.decode()
                        dims.append(d)
    return name, dims


class Model:
    """opset, nodes [(op, inputs, outputs, attrs)], initializers {name: array}, and the declared
    graph inputs/outputs [(name, dims)] (initializers excluded from inputs)."""

    def __init__(self, data):
        self.opset, self.nodes, self.init = None, [], {}
        inputs, self.outputs, graph = [], [], None
        for num, _, v in _fields(data):
            if num == 7:
                graph = v
            elif num == 8:
                domain, version = "", None
                for n2, _, v2 in _fields(v):
                    if n2 == 1:
                        domain = v2.decode()
                    elif n2 == 2:
                        version = v2
                if domain in ("", "ai.onnx"):
                    self.opset = version
        if graph is None:
            raise OnnxError("no graph in the file")
        for num, _, v in _fields(graph):
            if num == 1:
                op, ins, outs, attrs = "", [], [], {}
                for n2, _, v2 in _fields(v):
                    if n2 == 1:
                        ins.append(v2.decode())
                    elif n2 == 2:
                        outs.append(v2.decode())
                    elif n2 == 4:
                        op = v2.decode()
                    elif n2 == 5:
                        k, a = _attribute(v2)
                        attrs[k] = a
                self.nodes.append((op, ins, outs, attrs))
            elif num == 5:
                k, t = _tensor(v)
                self.init[k] = t
            elif num == 11:
                inputs.append(_value_info(v))
            elif num == 12:
                self.outputs.append(_value_info(v))
        self.inputs = [i for i in inputs if i[0] not in self.init]

    @classmethod
    def load(cls, path):
        with open(path, "rb") as f:
            return cls(f.read())

    def run(self, x):
        """Evaluates the graph on the single input x (float64 throughout)."""
        if len(self.inputs) != 1 or len(self.outputs) != 1:
            raise OnnxError(f"{len(self.inputs)} inputs / {len(self.outputs)} outputs, "
                            "expected 1 / 1")
        env = {k: v.astype(np.float64) if v.dtype.kind == "f" else v for k, v in self.init.items()}
        env[self.inputs[0][0]] = np.asarray(x, np.float64)
        for op, ins, outs, a in self.nodes:
            if op not in OPS:
                raise OnnxError(f"operator {op} is outside the set checked with OpenCV 4.6: {OPS}")
            args = [env[i] for i in ins if i]
            env[outs[0]] = _EVAL[op](a, *args)
        return env[self.outputs[0][0]]


def _pad2d(x, pads, value=0.0):
    t, l, b, r = pads if pads else (0, 0, 0, 0)
    return np.pad(x, ((0, 0), (0, 0), (t, b), (l, r)), constant_values=value)


def _conv(a, x, w, bias=None):
    if a.get("group", 1) != 1 or any(d != 1 for d in a.get("dilations", [1, 1])):
        raise OnnxError("Conv with groups or dilation is not used by this network")
    sh, sw = a.get("strides", [1, 1])
    kh, kw = w.shape[2:]
    win = sliding_window_view(_pad2d(x, a.get("pads")), (kh, kw), axis=(2, 3))[:, :, ::sh, ::sw]
    y = np.einsum("nchwij,ocij->nohw", win, w, optimize=True)
    return y if bias is None else y + bias.reshape(1, -1, 1, 1)


def _maxpool(a, x):
    if a.get("ceil_mode", 0) or any(d != 1 for d in a.get("dilations", [1, 1])):
        raise OnnxError("MaxPool with ceil_mode or dilation is not used by this network")
    kh, kw = a["kernel_shape"]
    sh, sw = a.get("strides", [1, 1])
    win = sliding_window_view(_pad2d(x, a.get("pads"), -np.inf), (kh, kw), axis=(2, 3))
    return win[:, :, ::sh, ::sw].max(axis=(4, 5))


def _gemm(a, x, w, c=None):
    x = x.T if a.get("transA", 0) else x
    w = w.T if a.get("transB", 0) else w
    y = a.get("alpha", 1.0) * (x @ w)
    return y if c is None else y + a.get("beta", 1.0) * c


def _flatten(a, x):
    axis = a.get("axis", 1)
    return x.reshape(int(np.prod(x.shape[:axis])), -1)


_EVAL = {
    "Conv": _conv,
    "MaxPool": _maxpool,
    "Gemm": _gemm,
    "Flatten": _flatten,
    "Relu": lambda a, x: np.maximum(x, 0.0),
    "Tanh": lambda a, x: np.tanh(x),
    "Mul": lambda a, x, y: x * y,
    "Add": lambda a, x, y: x + y,
}
