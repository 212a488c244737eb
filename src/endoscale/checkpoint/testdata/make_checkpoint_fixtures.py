#!/usr/bin/env python3
"""Writes the small checkpoint fixtures the C++ reader is tested on (committed next to this).

  state_{zip,legacy}.pth     an OrderedDict state dict: float32 / float64 / int64 / half tensors,
                             a transposed (non-contiguous) tensor, two views of one storage, an
                             nn.Parameter, a 0-d tensor, and non-tensor entries
  wrapped_{zip,legacy}.pth   {'model': DataParallel-style 'module.' keys, 'epoch': 3, 'step': 120}
  evil_{zip,legacy}.pth      a pickle that calls os.system: must be refused
  expected.json              the values the C++ test checks
"""
import json
import os
from collections import OrderedDict

import torch


class Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned",))


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    g = torch.Generator().manual_seed(3)
    base = torch.randn(4, 6, generator=g)
    state = OrderedDict()
    state["conv.weight"] = torch.randn(2, 3, 3, 3, generator=g)
    state["conv.bias"] = torch.randn(2, generator=g).double()
    state["bn.num_batches_tracked"] = torch.tensor(17, dtype=torch.int64)
    state["half"] = torch.randn(5, generator=g).half()
    state["transposed"] = base.t()
    state["row1"] = base[1]
    state["row2"] = base[2]
    state["param"] = torch.nn.Parameter(torch.arange(6, dtype=torch.float32).view(2, 3))
    state["scalar"] = torch.tensor(2.5)
    state["height"] = 192
    state["use_stereo"] = False
    state["name"] = "fixture"
    state["ratio"] = 0.25
    state["sizes"] = [1, (2, 3)]
    state["big"] = 2 ** 70
    state["negative"] = -300

    wrapped = {"model": OrderedDict(("module." + k, v) for k, v in state.items()
                                    if isinstance(v, torch.Tensor)),
               "epoch": 3, "step": 120}
    for fmt, zipfile in (("zip", True), ("legacy", False)):
        torch.save(state, os.path.join(here, f"state_{fmt}.pth"),
                   _use_new_zipfile_serialization=zipfile)
        torch.save(wrapped, os.path.join(here, f"wrapped_{fmt}.pth"),
                   _use_new_zipfile_serialization=zipfile)
        torch.save({"x": Evil()}, os.path.join(here, f"evil_{fmt}.pth"),
                   _use_new_zipfile_serialization=zipfile)

    expected = {k: {"shape": list(v.shape), "values": v.detach().double().flatten().tolist()}
                for k, v in state.items() if isinstance(v, torch.Tensor)}
    with open(os.path.join(here, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1)


if __name__ == "__main__":
    main()
