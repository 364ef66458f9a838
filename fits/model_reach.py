"""Which model reaches which row of the paper's Table 1: the README's table.

Run from the repository root: ``python fits/model_reach.py`` prints the Markdown table. For each
row: its ratio t_half / t_c; the shortest linear chain that reaches it (``chain_n``, n = 2..8; the
cascade and ``two_component`` share the chain of three's minimum 1.0780); the power m of the one
Raikova twitch with its times; and how many reported spreads the row lies from Fuglevand's single
ratio 1.6783; whether the cooperative model's and Ding's cones of ratios (0.2296 to 19.81 and
0.4361 to 3.695, their ``RATIO_RANGE``) hold the row with a latency from 0 to the class's largest.
"+ latency" counts t_c from the model's start after the latency the row's prior class allows
(``twitchfit.inputs.literature_priors``: at most a third of t_c). Reachability only: no fits are
run.
"""
from __future__ import annotations

from twitchfit.inputs.literature import load_literature
from twitchfit.inputs.literature_priors import literature_priors
from twitchfit.model.registry import get_model

CHAINS = tuple(f"chain_{n}" for n in range(2, 9))
#: The nonlinear models, whose reachable ratios are a cone (each gets a Table 1 spec where its cone
#: reaches the row: fits/make_table1_model_specs.py).
NONLINEAR = ("cooperative", "ding2003")


def shortest_chain(t_c: float, t_half: float) -> str:
    """The shortest chain that reaches the pair, or "none"."""
    for name in CHAINS:
        if get_model(name).reachability(t_c, t_half).feasible:
            return name
    return "none"


def cone_reaches(name: str, t_c: float, t_half: float, latency: float) -> bool:
    """Whether the cone model ``name`` reaches the pair with a latency from 0 to ``latency``
    (ms): the ratio t_half / (t_c - latency) only grows with it, so the two ends decide."""
    return any(get_model(name).reachability(start, t_half).feasible
               for start in (t_c, t_c - latency))


def rows():
    """One dict per Table 1 row (see the module docstring)."""
    out = []
    for _, row in load_literature().iterrows():
        t_c, t_half = float(row["t_c_ms"]), float(row["t_half_ms"])
        sd_c, sd_h = row["t_c_sd_ms"], row["t_half_sd_ms"]
        spreads = (float(sd_c), float(sd_h)) if sd_c == sd_c and sd_h == sd_h and sd_c > 0 \
            and sd_h > 0 else (0.1 * t_c, 0.1 * t_half)
        latency = literature_priors(row).onset_max_ms
        fuglevand = get_model("fuglevand").reachability(t_c, t_half, *spreads)
        out.append({
            "id": row["id"], "t_c": t_c, "t_half": t_half, "ratio": t_half / t_c,
            "cascade": get_model("biomimetic").reachability(t_c, t_half).feasible,
            "cascade_latency": get_model("biomimetic").reachability(t_c - latency,
                                                                    t_half).feasible,
            "chain": shortest_chain(t_c, t_half),
            "chain_latency": shortest_chain(t_c - latency, t_half),
            "raikova_power": get_model("raikova").reachability(t_c, t_half).summary[
                "power_needed"],
            "fuglevand_sd": fuglevand.distance_sd,
            **{name: cone_reaches(name, t_c, t_half, latency) for name in NONLINEAR},
        })
    return out


def markdown() -> str:
    lines = ["| Table 1 row | t_c, t_1/2 (ms) | ratio | biomimetic, two_component (+ latency) "
             "| shortest chain (+ latency) | raikova m | fuglevand: spreads off | cooperative "
             "| ding2003 |",
             "|---|---|---|---|---|---|---|---|---|"]
    for item in rows():
        def yes(flag):
            return "yes" if flag else "no"

        lines.append(
            f"| {item['id']} | {item['t_c']:g}, {item['t_half']:g} | {item['ratio']:.3f} | "
            f"{yes(item['cascade'])} ({yes(item['cascade_latency'])}) | {item['chain']} "
            f"({item['chain_latency']}) | {item['raikova_power']:.2f} | "
            f"{'on it' if item['fuglevand_sd'] == 0 else format(item['fuglevand_sd'], '.1f')} | "
            f"{yes(item['cooperative'])} | {yes(item['ding2003'])} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown())
