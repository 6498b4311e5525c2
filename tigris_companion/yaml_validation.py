"""YAML files -> strict pydantic models, with every problem reported at once (pure).

`parse_yaml_model(text, Model, source)` composes the YAML (to know each key's line), validates
it with a strict pydantic model and, if anything is wrong, raises one `ConfigError` listing
every problem with its dotted key path (`vehicle.start.alt_agl_m`, `prior.gaussians[2]`), its
1-based YAML line and the bad value. Duplicate keys and the problems found by an optional
whole-file `semantic_check(model) -> [InputProblem]` are reported the same way. Used by the
mission file (config.py) and the service settings (service/settings.py).

Hostile input is bounded before anything is built (limits in docs/mission-file.md, "Limits"):
the file's size (`MAX_FILE_BYTES`), its nesting depth (`MAX_DEPTH`, which also stops recursive
anchors), the number of aliases and of nodes once aliases are expanded (`MAX_ALIASES`,
`MAX_NODES`: a "billion laughs" is refused at once), integer digits (`MAX_INT_DIGITS`), and
only YAML's plain core types may appear (no `!!binary`, `!!set`, `!custom` tags). Every number
must be finite: NaN and infinities are reported with their key path.

A message names keys, never echoes a file that is not YAML (`/etc/shadow` given as a mission
file): a top level whose keys are not names (`KEY_NAME`: letters, digits and `_`, at most 64) is
refused as a whole, without quoting it; a key that is not a name is shown as `(a key that is
not a name)` wherever it sits; a custom tag, an anchor's name and whatever longer than one
character a YAML syntax error quotes are left out.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Collection, Mapping
from pathlib import Path
from typing import TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from tigris_companion.errors import ConfigError, InputProblem

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """The base of every file model: unknown keys refused, frozen, no type coercion, finite numbers."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

MAX_FILE_BYTES = 512 << 10  # 512 KiB: a 2,000-vertex lat/lon polygon is about 52 kB
MAX_DEPTH = 20  # nested mappings and lists
MAX_ALIASES = 100
MAX_NODES = 100_000  # scalars, lists and mappings, counting every alias expansion
MAX_INT_DIGITS = 30
_TAG = "tag:yaml.org,2002:"
KEY_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")  # what a key must look like to be shown in a message
HIDDEN_KEY = "(a key that is not a name)"
_QUOTED = re.compile(r"'(?:[^'\\]|\\.)*'|\"(?:[^\"\\]|\\.)*\"")  # the quoted parts of a PyYAML message
# (one quoted character, such as ':', is YAML's syntax and stays; anything longer is the file's)
ALLOWED_TAGS = frozenset(_TAG + t for t in ("str", "int", "float", "bool", "null", "map", "seq", "timestamp", "merge"))


if yaml.__with_libyaml__:  # libyaml scans and parses about 10x faster than PyYAML's pure-Python reader

    class _SafeEvents(yaml.composer.Composer, yaml._yaml.CParser, yaml.constructor.SafeConstructor, yaml.resolver.Resolver):
        """libyaml's parser under PyYAML's (Python) composer and safe constructor."""

        def __init__(self, text: str):
            yaml._yaml.CParser.__init__(self, text)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)
            yaml.composer.Composer.__init__(self)
else:
    _SafeEvents = yaml.SafeLoader


class _Bounded(_SafeEvents):
    """A safe loader refusing, while composing, depth beyond MAX_DEPTH, more than MAX_ALIASES aliases and
    more than MAX_NODES nodes (so that a huge flat list stops early)."""

    def __init__(self, text: str):
        super().__init__(text)
        self._depth = 0
        self._aliases = 0
        self._nodes = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise _Refused(f"more than {MAX_ALIASES} aliases", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise _Refused(f"more than {MAX_NODES} values", self.peek_event().start_mark)
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _Refused(f"nested deeper than {MAX_DEPTH} levels", self.peek_event().start_mark)
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


class _Refused(Exception):
    """A structural limit was hit; carries the YAML mark where it was hit."""

    def __init__(self, message: str, mark, path: str = "(file)"):
        super().__init__(message)
        self.line = mark.line + 1 if mark is not None else None
        self.path = path


def _check_nodes(root: yaml.Node) -> None:
    """Walk the composed graph (aliases expanded): node budget, depth, tags, integer digits."""
    budget = MAX_NODES
    stack: list[tuple[yaml.Node, tuple]] = [(root, ())]
    while stack:
        node, path = stack.pop()
        budget -= 1
        if budget < 0:
            raise _Refused(f"more than {MAX_NODES} values once aliases are expanded", node.start_mark)
        if len(path) >= MAX_DEPTH:
            raise _Refused(f"nested deeper than {MAX_DEPTH} levels (a recursive anchor?)", node.start_mark, dotted(path))
        if node.tag not in ALLOWED_TAGS:
            raise _Refused(f"tag {_tag_shown(node.tag)} is not allowed (only plain strings, numbers, booleans, "
                           "null, lists and mappings)", node.start_mark, dotted(path))
        if isinstance(node, yaml.ScalarNode):
            if node.tag == _TAG + "int" and sum(c.isdigit() for c in node.value) > MAX_INT_DIGITS:
                raise _Refused(f"an integer of more than {MAX_INT_DIGITS} digits", node.start_mark, dotted(path))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((child, path + (i,)) for i, child in enumerate(node.value))
        else:
            for key, value in node.value:
                name = key.value if isinstance(key, yaml.ScalarNode) else "?"
                stack.append((key, path + (name,)))
                stack.append((value, path + (name,)))


def _not_plain(data, lines: Mapping[tuple, int], path: tuple = ()) -> list[InputProblem]:
    """A InputProblem for every NaN or infinite number and every key that is not a string."""
    if isinstance(data, float) and not math.isfinite(data):
        return [InputProblem(dotted(path), f"must be a finite number (got {data!r})", line_for(path, lines))]
    found: list[InputProblem] = []
    if isinstance(data, dict):
        for key, value in data.items():
            if not isinstance(key, str):
                found.append(InputProblem(dotted(path), f"a key that is not a string ({type(key).__name__}, "
                                                        "not shown)", line_for(path, lines)))
                continue
            found += _not_plain(value, lines, path + (key,))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            found += _not_plain(value, lines, path + (i,))
    return found


def compose_bounded(text: str, source: str):
    """(constructed data, composed root) of YAML `text` within the limits above; ConfigError otherwise."""
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_FILE_BYTES:
        raise ConfigError(source, [InputProblem("(file)", f"{size} bytes is larger than the limit of {MAX_FILE_BYTES}")])
    loader = None
    try:
        loader = _Bounded(text)  # the reader refuses control characters here
        root = loader.get_single_node()
        if root is None:
            return None, None
        _check_nodes(root)
        return loader.construct_document(root), root
    except _Refused as err:
        raise ConfigError(source, [InputProblem(err.path, str(err), err.line)]) from None
    except yaml.reader.ReaderError as err:
        code = ord(err.character) if isinstance(err.character, str) else err.character
        raise ConfigError(source, [InputProblem("(file)", f"not valid YAML: character #x{code:04x} at offset "
                                                     f"{err.position} is not allowed")]) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        raise ConfigError(source, [InputProblem("(file)", f"not valid YAML: {_unquoted(err)}", line)]) from None
    finally:
        if loader is not None:
            loader.dispose()


def node_lines(node: yaml.Node, path: tuple = (), out: dict | None = None, dupes: list | None = None) -> dict:
    """Map every key path in a composed YAML tree to its 1-based line; collect duplicate keys."""
    out = {} if out is None else out
    out[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        seen = set()
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else repr(key_node.tag)
            if key in seen and dupes is not None:
                dupes.append(InputProblem(dotted(path + (key,)), "duplicate key", key_node.start_mark.line + 1))
            seen.add(key)
            out[path + (key,)] = key_node.start_mark.line + 1
            node_lines(value_node, path + (key,), out, dupes)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            node_lines(item, path + (i,), out, dupes)
    return out


def _short(value) -> str:
    """repr of a bad value, cut to 80 characters (a 4,000-character URL is not shown whole)."""
    text = repr(value)
    return text if len(text) <= 80 else f"{text[:60]}... ({len(text)} characters)"


def dotted(loc: tuple) -> str:
    """('prior', 'gaussians', 2, 'peak') -> 'prior.gaussians[2].peak'."""
    text = ""
    for part in loc:
        part = part if isinstance(part, int) or KEY_NAME.fullmatch(str(part)) else HIDDEN_KEY
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "(top level)"


def split(path: str) -> tuple:
    """Inverse of `dotted`: 'prior.gaussians[2].peak' -> ('prior', 'gaussians', 2, 'peak')."""
    parts: list = []
    for token in path.replace("]", "").replace("[", ".").split("."):
        parts.append(int(token) if token.isdigit() else token)
    return tuple(parts)


def line_for(loc: tuple, lines: Mapping[tuple, int]) -> int | None:
    """The line of the deepest existing prefix of `loc` (a missing key points at its parent)."""
    for n in range(len(loc), -1, -1):
        if loc[:n] in lines:
            return lines[loc[:n]]
    return None


def problems_from_validation(err: ValidationError, lines: Mapping[tuple, int],
                             union_tags: Mapping[str, Collection[str]] | None = None,
                             renamed: Mapping[str, str] | None = None) -> list[InputProblem]:
    """pydantic errors -> Problems with key path, line and the bad value.

    `union_tags` maps a top-level key to the discriminator tags pydantic inserts into error
    locations under it (e.g. {"sensor": ("logistic", "table")}); they are dropped from the path.
    `renamed` maps the dotted path of a key that was renamed to its new path: such an unknown
    key is reported with its new name.
    """
    union_tags, renamed = union_tags or {}, renamed or {}
    problems = []
    for e in err.errors():
        tags = union_tags.get(e["loc"][0], ()) if e["loc"] else ()
        loc = tuple(p for p in e["loc"] if p not in tags)
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] not in ("missing", "extra_forbidden") and "input" in e and not isinstance(e["input"], (dict, list)):
            msg += f" (got {_short(e['input'])})"
        if e["type"] == "extra_forbidden":
            msg = f"unknown key: renamed to {renamed[dotted(loc)]}" if dotted(loc) in renamed else "unknown key"
        problems.append(InputProblem(dotted(loc), msg, line_for(loc, lines)))
    return problems


def parse_yaml_model(text: str, model_cls: type[M], source: str, *,
                     semantic_check: Callable[[M], list[InputProblem]] | None = None,
                     union_tags: Mapping[str, Collection[str]] | None = None,
                     renamed: Mapping[str, str] | None = None,
                     top_level_hint: str = "the file is a mapping of keys") -> M:
    """Validate YAML `text` as `model_cls`; raise ConfigError(source, every problem found).

    `union_tags` and `renamed` (old dotted key path -> new one): see `problems_from_validation`.
    """
    data, root = compose_bounded(text, source)
    why = _not_a_mapping_of_names(data, top_level_hint)
    if why is not None:
        raise ConfigError(source, [InputProblem("(top level)", why, 1)])
    dupes: list[InputProblem] = []
    lines = node_lines(root, dupes=dupes)
    not_plain = _not_plain(data, lines)
    if not_plain:
        raise ConfigError(source, dupes + not_plain)
    try:
        # Through JSON so that strict mode accepts YAML's natural forms (lists for tuples).
        model = model_cls.model_validate_json(json.dumps(data, default=str))
    except ValidationError as err:
        raise ConfigError(source, dupes + problems_from_validation(err, lines, union_tags, renamed)) from None
    semantic = semantic_check(model) if semantic_check is not None else []
    problems = dupes + [InputProblem(p.path, p.message, p.line or line_for(split(p.path), lines)) for p in semantic]
    if problems:
        raise ConfigError(source, problems)
    return model


def _not_a_mapping_of_names(data, hint: str) -> str | None:
    """Why the top level is not a mapping of names (`hint` says what it should be), or None.

    A mapping whose keys are not all names is not one of our files (`/etc/shadow`'s lines read as
    keys): it is refused as a whole and none of it is quoted.
    """
    if not isinstance(data, dict):
        return hint
    if not all(isinstance(k, str) and KEY_NAME.fullmatch(k) for k in data):
        return f"{hint}; this file's keys are not names, so nothing of it is shown"
    return None


def _tag_shown(tag: str) -> str:
    """A YAML core tag by its name (`!!binary`); any other tag is content, and not shown."""
    return f"!!{tag.removeprefix(_TAG)}" if tag.startswith(_TAG) and KEY_NAME.fullmatch(tag.removeprefix(_TAG)) \
        else "(a custom tag, not shown)"


def _unquoted(err: yaml.YAMLError) -> str:
    """A YAML error's problem without what it quotes of the file (an alias's name, a character)."""
    problem = str(getattr(err, "problem", None) or type(err).__name__)
    return _QUOTED.sub(lambda m: m.group() if len(m.group()) <= 3 else "(not shown)", problem)  # ':' is syntax


def read_config_text(path: Path) -> str:
    """A config file's text; ConfigError if it cannot be read, is too large or is not UTF-8."""
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
        if len(data) > MAX_FILE_BYTES:
            raise ConfigError(str(path), [InputProblem("(file)", f"larger than the limit of {MAX_FILE_BYTES} bytes")])
        return data.decode("utf-8")
    except OSError as err:
        raise ConfigError(str(path), [InputProblem("(file)", f"cannot read: {err.strerror}")]) from None
    except UnicodeDecodeError as err:
        raise ConfigError(str(path), [InputProblem("(file)", f"not UTF-8 text (byte {err.start})")]) from None


def key_line(path: str | Path, key: str) -> int | None:
    """The 1-based line of the top-level ``key`` in the YAML file at ``path``; None if it cannot be told."""
    try:
        text = read_config_text(Path(path))
    except ConfigError:
        return None
    return text_key_line(text, str(path), (key,))


def text_key_line(text: str, source: str, loc: tuple) -> int | None:
    """The 1-based line of the key at ``loc`` (a key path, e.g. ("terrain", "dem")) in YAML ``text``; None if
    it cannot be told."""
    try:
        _, root = compose_bounded(text, source)
    except ConfigError:
        return None
    return None if root is None else node_lines(root).get(loc)
