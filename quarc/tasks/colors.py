"""Colour names: the vocabulary of bowl colours, spelling normalisation, typo repair."""

from __future__ import annotations

from quarc.strict import did_you_mean

#: Bowl colour names the project knows (used in skill names like ``move_to_blue_bowl``).
COLOR_NAMES = (
    "red", "green", "blue", "white", "yellow", "purple", "pink", "orange", "grey",
    "black", "brown", "cyan", "teal", "gold", "silver", "beige", "navy", "violet",
)

#: Spellings that mean the same colour; the value is the canonical name.
SYNONYMS = {"gray": "grey"}

#: A default matplotlib colour for each name, used when a task gives none.
DEFAULT_COLORCODES = {
    "red": "darkred", "green": "palegreen", "blue": "cornflowerblue", "white": "white",
    "yellow": "gold", "purple": "mediumpurple", "pink": "pink", "orange": "coral",
    "grey": "slategrey", "black": "black", "brown": "saddlebrown", "cyan": "cyan",
    "teal": "teal", "gold": "gold", "silver": "silver", "beige": "beige", "navy": "navy",
    "violet": "violet",
}


def edit_distance(a: str, b: str) -> int:
    """Edit distance counting insertions, deletions, substitutions and swaps of neighbours."""
    if a == b:
        return 0
    d = [[0] * (len(b) + 1) for _ in range(len(a) + 1)]
    for i in range(len(a) + 1):
        d[i][0] = i
    for j in range(len(b) + 1):
        d[0][j] = j
    for i in range(1, len(a) + 1):
        for j in range(1, len(b) + 1):
            cost = a[i - 1] != b[j - 1]
            d[i][j] = min(d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost)
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                d[i][j] = min(d[i][j], d[i - 2][j - 2] + 1)
    return d[-1][-1]


#: A colour word within this many edits of a known colour is read as a typo of it
#: ("purlple", "pirple", "yello" are one edit away; "grey" and "red" are two apart and stay apart).
TYPO_DISTANCE = 1


def closest(word: str, candidates, max_distance: int = TYPO_DISTANCE) -> str | None:
    """The unique candidate within ``max_distance`` edits of ``word`` that is nearest, else None."""
    # a length difference is a lower bound of the distance: skip what cannot be close (bounded work)
    scored = sorted((edit_distance(word, c), c) for c in candidates if abs(len(word) - len(c)) <= max_distance)
    if not scored or scored[0][0] > max_distance:
        return None
    if len(scored) > 1 and scored[1][0] == scored[0][0]:
        return None  # ambiguous: two colours equally close
    return scored[0][1]


def canonical(color: str) -> str:
    c = color.strip().lower()
    return SYNONYMS.get(c, c)


def normalise_container_color(raw: str) -> tuple[str, str | None]:
    """Return the colour to use for a container and a note when it was changed."""
    c = canonical(raw)
    note = None
    if c != raw:
        note = f"colour {raw!r} read as {c!r}"
    if c in COLOR_NAMES:
        return c, note
    fixed = closest(c, COLOR_NAMES)
    if fixed is not None:
        return fixed, f"colour {raw!r} read as {fixed!r} (typo)"
    return c, note


#: The colour codes a task may give (``colorcode``: how a bowl or a topping is drawn): the 148
#: CSS4 named colours, which are matplotlib's named colours and Pillow's colour table (the
#: renderer, :mod:`quarc.sim.colors`), or ``#rgb`` / ``#rrggbb``. Case and spaces do not matter
#: (``Dark Red`` is ``darkred``), as for the renderer. Anything else is refused with "did you
#: mean": an unknown name would be drawn mid grey without a word.
CSS4_NAMES = frozenset("""
aliceblue antiquewhite aqua aquamarine azure beige bisque black blanchedalmond blue blueviolet brown
burlywood cadetblue chartreuse chocolate coral cornflowerblue cornsilk crimson cyan darkblue darkcyan
darkgoldenrod darkgray darkgreen darkgrey darkkhaki darkmagenta darkolivegreen darkorange darkorchid
darkred darksalmon darkseagreen darkslateblue darkslategray darkslategrey darkturquoise darkviolet
deeppink deepskyblue dimgray dimgrey dodgerblue firebrick floralwhite forestgreen fuchsia gainsboro
ghostwhite gold goldenrod gray green greenyellow grey honeydew hotpink indianred indigo ivory khaki
lavender lavenderblush lawngreen lemonchiffon lightblue lightcoral lightcyan lightgoldenrodyellow
lightgray lightgreen lightgrey lightpink lightsalmon lightseagreen lightskyblue lightslategray
lightslategrey lightsteelblue lightyellow lime limegreen linen magenta maroon mediumaquamarine
mediumblue mediumorchid mediumpurple mediumseagreen mediumslateblue mediumspringgreen mediumturquoise
mediumvioletred midnightblue mintcream mistyrose moccasin navajowhite navy oldlace olive olivedrab
orange orangered orchid palegoldenrod palegreen paleturquoise palevioletred papayawhip peachpuff peru
pink plum powderblue purple rebeccapurple red rosybrown royalblue saddlebrown salmon sandybrown
seagreen seashell sienna silver skyblue slateblue slategray slategrey snow springgreen steelblue tan
teal thistle tomato turquoise violet wheat white whitesmoke yellow yellowgreen
""".split())

_HEX = frozenset("0123456789abcdef")


def colorcode_key(code: str) -> str:
    """A colour code as the renderer reads it: lower case, no spaces."""
    return code.strip().lower().replace(" ", "")


def colorcode_problem(code: str, bowl: str | None = None) -> str | None:
    """Why ``code`` is not a colour code the scene can draw, or None when it is one.

    The suggestion is the nearest colour name, else (for a bowl's own code) the code a bowl of
    that colour is drawn with when it gives none.
    """
    c = colorcode_key(code)
    if c in CSS4_NAMES:
        return None
    if c.startswith("#") and len(c) in (4, 7) and set(c[1:]) <= _HEX:
        return None
    hint = did_you_mean(c[:40], CSS4_NAMES)
    if not hint and bowl is not None:
        default = DEFAULT_COLORCODES.get(normalise_container_color(bowl)[0])
        if default:
            hint = f"; did you mean {default!r} (how a {normalise_container_color(bowl)[0]} bowl is drawn)?"
    return (f"unknown colour code {code[:40]!r}{hint} (a CSS4/matplotlib colour name such as 'cornflowerblue', "
            "or '#rrggbb')")
