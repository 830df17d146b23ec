"""Grammar-constrained greedy decoding without checking the whole vocabulary at every token.

llama-cpp-python applies the grammar to all 262,144 Gemma tokens before each greedy pick,
which costs ~35 ms per token on two cores (more than the model itself). This sampler does what
llama.cpp's own ``common_sampler`` does: take the greedy token first and ask the grammar about
that one token; when the grammar rejects it, ask about the 64 most likely tokens; only when it
rejects all of them, apply the grammar to every token. The chosen token is the best allowed
token in every case, so the answers are identical to the full check; only the time differs.

Used only for greedy decoding (temperature 0, no penalties, no logits processors); anything
else goes to llama-cpp-python's own sampler chain.
"""

from __future__ import annotations

import ctypes
import math


class GreedyGrammarSampler:
    """Stands in for ``llama_cpp._internals.LlamaSampler`` inside ``Llama.sample``."""

    TOP = 64

    def __init__(self, llama, grammar_text: str, root: str = "root"):
        import llama_cpp  # heavy: this module is used only once quarc.models.local loads llama.cpp
        import numpy as np  # with llama.cpp, which needs it

        self._lc = llama_cpp
        self._np = np
        self.n_vocab = llama.n_vocab()
        self.grammar = llama_cpp.llama_sampler_init_grammar(llama._model.vocab, grammar_text.encode("utf-8"),
                                                            root.encode("utf-8"))
        if not self.grammar:
            raise ValueError("the grammar does not parse")
        self._one = (llama_cpp.llama_token_data * 1)()
        self._one_arr = llama_cpp.llama_token_data_array(data=self._one, size=1, selected=-1, sorted=False)
        dtype = np.dtype([("id", np.int32), ("logit", np.float32), ("p", np.float32)], align=True)
        assert dtype.itemsize == ctypes.sizeof(llama_cpp.llama_token_data)
        self._full = np.zeros(self.n_vocab, dtype=dtype)
        self._full["id"] = np.arange(self.n_vocab, dtype=np.int32)
        self._full_arr = llama_cpp.llama_token_data_array(
            data=ctypes.cast(self._full.ctypes.data, llama_cpp.llama_token_data_p), size=self.n_vocab, selected=-1,
            sorted=False)
        self._top = np.zeros(self.TOP, dtype=dtype)
        self._top_arr = llama_cpp.llama_token_data_array(
            data=ctypes.cast(self._top.ctypes.data, llama_cpp.llama_token_data_p), size=self.TOP, selected=-1,
            sorted=False)
        self.fast = self.top = self.slow = 0

    def sample(self, ctx, idx: int = -1) -> int:
        lc, np = self._lc, self._np
        ptr = lc.llama_get_logits_ith(ctx.ctx, idx)
        logits = np.ctypeslib.as_array(ptr, shape=(self.n_vocab,))
        best = int(np.argmax(logits))
        self._one[0].id, self._one[0].logit, self._one[0].p = best, float(logits[best]), 0.0
        self._one_arr.size, self._one_arr.selected, self._one_arr.sorted = 1, -1, False
        lc.llama_sampler_apply(self.grammar, ctypes.byref(self._one_arr))
        if not math.isinf(self._one[0].logit):
            token = best
            self.fast += 1
        else:
            token = self._best_of_top(logits)
            if token is None:
                self.slow += 1
                self._full["logit"] = logits
                self._full_arr.size, self._full_arr.selected, self._full_arr.sorted = self.n_vocab, -1, False
                lc.llama_sampler_apply(self.grammar, ctypes.byref(self._full_arr))
                masked = self._full["logit"][: self._full_arr.size]
                token = int(self._full["id"][int(np.argmax(masked))])
            else:
                self.top += 1
        lc.llama_sampler_accept(self.grammar, token)
        return token

    def _best_of_top(self, logits) -> int | None:
        """The best allowed token among the ``TOP`` most likely, or None when none is allowed.

        If one of them is allowed, the best allowed one is the best allowed overall: every
        other token has a lower logit. Ties go to the lower id, as in the greedy sampler.
        """
        lc, np = self._lc, self._np
        k = self.TOP
        idx = np.argpartition(logits, -k)[-k:]
        vals = logits[idx]
        order = np.lexsort((idx, -vals))
        idx, vals = idx[order], vals[order]
        self._top["id"] = idx.astype(np.int32)
        self._top["logit"] = vals
        self._top["p"] = 0.0
        self._top_arr.size, self._top_arr.selected, self._top_arr.sorted = k, -1, False
        lc.llama_sampler_apply(self.grammar, ctypes.byref(self._top_arr))
        allowed = np.flatnonzero(np.isfinite(self._top["logit"][:k]))
        if not len(allowed):
            return None
        if vals[allowed[0]] == vals[-1] and np.sum(logits == vals[allowed[0]]) > 1:
            return None  # a tie that reaches past the window: let the full check decide
        return int(self._top["id"][allowed[0]])

    def accept(self, token: int) -> None:  # llama_sampler_sample accepts for a chain; here sample() does
        pass

    def reset(self) -> None:
        self._lc.llama_sampler_reset(self.grammar)

    def close(self) -> None:
        if self.grammar:
            self._lc.llama_sampler_free(self.grammar)
            self.grammar = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass


def llama_class():
    """A ``Llama`` subclass that uses :class:`GreedyGrammarSampler` when it can."""
    from llama_cpp import Llama  # heavy: only when the embedded model loads

    class QuarcLlama(Llama):
        fast_grammar = True

        def _init_sampler(self, *args, **kw):
            grammar = kw.get("grammar")
            simple = (kw.get("temp", 0.8) == 0.0 and kw.get("logits_processor") is None
                      and kw.get("repeat_penalty", 1.0) == 1.0 and kw.get("frequency_penalty", 0.0) == 0.0
                      and kw.get("presence_penalty", 0.0) == 0.0 and not args)
            if grammar is not None and self.fast_grammar and simple:
                return GreedyGrammarSampler(self, grammar._grammar, grammar._root)
            return super()._init_sampler(*args, **kw)

    return QuarcLlama
