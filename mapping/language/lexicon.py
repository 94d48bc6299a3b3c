"""The closed-class lexicon of the narration parser: relation phrases, copulas, determiners, verbs.

Relation phrases map many surface forms onto the canonical relation names of issue 5 (the
spatial-description-clause relations of G³, Tellex et al. 2011, that the paper's §IV-C.2 grounds).
Multi-word phrases are matched longest first by :mod:`mapping.language.parser`, so "across from"
wins over "across" and "to the left of" over "to".
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

CANONICAL_RELATIONS: tuple[str, ...] = (
    "near", "far_from", "next_to", "in_front_of", "behind", "left_of", "right_of", "across_from",
    "across", "down", "at_end_of", "past", "through", "between", "around", "in",
)
#: Projective relations: without a landmark phrase the viewer (the robot) is the landmark.
PROJECTIVE: frozenset[str] = frozenset({"in_front_of", "behind", "left_of", "right_of"})


@dataclass(frozen=True)
class RelationEntry:
    """One surface form: its canonical relation, and whether it already names the robot ("to our left")."""

    relation: str
    robot: bool = False
    #: The phrase may end the clause without a landmark phrase ("the kitchen is ahead").
    optional_landmark: bool = False


def _side_phrases() -> dict[str, RelationEntry]:
    out: dict[str, RelationEntry] = {}
    dets = {"the": False, "your": True, "our": True, "my": True, "": False}
    middles = ("", "hand", "hand side", "side")
    for side, prep, (det, robot), mid in product(("left", "right"), ("on", "to", "at"), dets.items(), middles):
        rel = f"{side}_of"
        words = " ".join(w for w in (prep, det, side, mid) if w)
        out[words] = RelationEntry(rel, robot=robot, optional_landmark=True)
        if not robot:
            out[words + " of"] = RelationEntry(rel)
    out["left of"] = RelationEntry("left_of")
    out["right of"] = RelationEntry("right_of")
    return out


def _build() -> dict[str, RelationEntry]:
    r = RelationEntry
    table: dict[str, RelationEntry] = {
        # near / far
        "near": r("near"), "near to": r("near"), "nearby": r("near", optional_landmark=True),
        "close to": r("near"), "close by": r("near", optional_landmark=True), "not far from": r("near"),
        "in the vicinity of": r("near"), "at": r("near"), "by": r("next_to"),
        "far from": r("far_from"), "far away from": r("far_from"), "a long way from": r("far_from"),
        "away from": r("far_from"),
        # next to
        "next to": r("next_to"), "right next to": r("next_to"), "beside": r("next_to"),
        "besides": r("next_to"), "adjacent to": r("next_to"), "alongside": r("next_to"),
        "next door to": r("next_to"), "on the side of": r("next_to"),
        # projective
        "in front of": r("in_front_of"), "ahead of": r("in_front_of"),
        "ahead": r("in_front_of", optional_landmark=True), "straight ahead": r("in_front_of", optional_landmark=True),
        "in front": r("in_front_of", optional_landmark=True),
        "behind": r("behind", optional_landmark=True), "in back of": r("behind"),
        "back of": r("behind"), "at the back of": r("behind"),
        # across
        "across from": r("across_from"), "opposite": r("across_from"), "opposite to": r("across_from"),
        "opposite of": r("across_from"), "directly across from": r("across_from"),
        "across the hall from": r("across_from"), "across the hallway from": r("across_from"),
        "across the corridor from": r("across_from"), "facing": r("across_from"),
        "across": r("across"),
        # along the landmark's axis
        "down": r("down"), "further down": r("down"), "farther down": r("down"), "up": r("down"),
        "all the way down": r("down"), "along": r("down"), "down along": r("down"), "further along": r("down"),
        "at the end of": r("at_end_of"), "at the far end of": r("at_end_of"), "at the other end of": r("at_end_of"),
        "on the end of": r("at_end_of"), "at the top of": r("at_end_of"), "at the bottom of": r("at_end_of"),
        "at the end": r("at_end_of", optional_landmark=True),
        "to the end of": r("at_end_of"), "to the far end of": r("at_end_of"), "to the other end of": r("at_end_of"),
        # path relations
        "past": r("past"), "just past": r("past"), "passed": r("past"), "beyond": r("past"),
        "after": r("past"), "right after": r("past"), "just after": r("past"), "just beyond": r("past"),
        "through": r("through"), "thru": r("through"), "via": r("through"),
        "between": r("between"), "in between": r("between"),
        "around": r("around"), "around the corner from": r("around"),
        # containment
        "in": r("in"), "inside": r("in"), "inside of": r("in"), "within": r("in"), "into": r("in"),
    }
    table.update(_side_phrases())
    return table


RELATIONS: dict[str, RelationEntry] = _build()
#: Longest phrase first, as token tuples, for the longest-match lexer.
RELATION_PHRASES: tuple[tuple[str, ...], ...] = tuple(
    sorted((tuple(p.split()) for p in RELATIONS), key=lambda t: -len(t))
)

DETERMINERS = frozenset({"the", "a", "an", "that", "these", "those", "our", "my", "your", "his", "her",
                         "its", "their", "some", "another", "one"})
COPULAS = frozenset({"is", "are", "was", "be", "'s"})
ROBOT_WORDS = frozenset({"us", "you", "me", "robot", "yourself"})
SUBJECT_PRONOUNS = frozenset({"we", "i", "you"})
GENERIC_HEADS = frozenset({"room", "place", "area", "space", "one", "spot", "door", "doorway"})
INTENSIFIERS = frozenset({"right", "just", "directly", "further", "farther", "immediately", "also", "then",
                          "somewhere", "located", "situated", "found", "only"})
NEGATIONS = frozenset({"not", "never", "no", "nowhere", "neither", "nor", "nothing", "none", "n't"})
WH_WORDS = frozenset({"what", "where", "which", "who", "whom", "whose", "how", "why", "when"})
AUX_FIRST = frozenset({"is", "are", "was", "were", "do", "does", "did", "can", "could", "would", "will",
                       "shall", "should", "may", "might", "am", "have", "has"})
FILLERS = frozenset({"ok", "okay", "so", "now", "and", "then", "alright", "well", "um", "uh", "hey", "please",
                     "next", "finally", "first", "oh"})
COMMAND_VERBS = frozenset({
    "go", "take", "turn", "walk", "head", "follow", "stop", "wait", "come", "move", "drive", "exit", "enter",
    "continue", "proceed", "make", "pass", "climb", "keep", "leave", "cross", "bear", "veer", "face", "find",
    "bring", "show", "remember", "label", "call", "name", "step", "travel", "approach", "descend", "ascend",
    "navigate", "pause", "stand", "stay", "walkthrough", "rotate", "run", "return", "get", "hang", "use", "start",
    "begin", "open", "close", "pick", "put", "let", "do", "try", "locate", "reach", "stroll", "round", "loop",
    "curve", "hook", "swing", "move", "jog", "advance", "traverse", "slight", "halt", "ride", "wander", "circle",
    "finish", "end", "arrive", "back", "head", "veer", "sit", "look",
})
EGO_VERBS = frozenset({"entering", "arrived", "reached", "entered", "arriving", "standing", "inside", "now"})
EGO_PREPS = frozenset({"in", "at", "inside", "into"})
DEICTIC = frozenset({"this", "here"})
PREPOSITIONS = frozenset({"of", "with", "on", "to", "from", "for", "onto", "out", "toward", "towards", "off",
                          "over", "under", "above", "below", "beneath", "upstairs", "downstairs", "outside",
                          "underneath", "against", "atop", "upon", "without"})
COORDINATORS = frozenset({"and", ",", "or", "but", "while", "where", "which"})
#: Relations of a path: in a command they describe the addressee's motion, not the noun before them.
PATH_RELATIONS = frozenset({"down", "past", "through", "across", "around", "in"})
#: Words that end a noun phrase in a command ("take a hard left through the door").
COMMAND_NP_STOP = frozenset({"left", "right", "straight", "forward", "forwards", "midway", "slightly", "hard",
                             "back", "around", "again", "onward", "onwards", "ahead", "there", "halfway", "until"})


def is_verb_form(word: str) -> bool:
    """A command verb or its -ing / -s form ("walking", "stopping", "taking", "leads")."""
    if word in COMMAND_VERBS:
        return True
    stems: list[str] = []
    if word.endswith("ing") and len(word) > 5:
        st = word[:-3]
        stems += [st, st + "e", st[:-1] if len(st) > 2 and st[-1] == st[-2] else st]
    if word.endswith("s") and len(word) > 3:
        stems.append(word[:-1])
    return any(st in COMMAND_VERBS | {"lead", "look", "face", "open"} for st in stems)
