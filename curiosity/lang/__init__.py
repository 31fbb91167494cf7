"""The CLEVR-Robot question language: scenes, relations, programs, templates and answering.

Pure numpy; imports neither MuJoCo, Gymnasium nor torch. See ``docs/language.md``.
"""

from curiosity.lang.answerer import (
    Answerer,
    CacheInfo,
    GroundTruthAnswerer,
    SceneBatch,
    answer,
)
from curiosity.lang.compiled import CompiledQuestions, compile_questions
from curiosity.lang.executor import execute
from curiosity.lang.parser import QuestionParseError, parse_question
from curiosity.lang.program import NODE_TYPES, Node, Program, relation_triples
from curiosity.lang.question import (
    FAMILIES,
    Question,
    enumerate_questions,
    family_for_hops,
    make_question,
)
from curiosity.lang.relations import (
    RELATION_MAX_DISTANCE,
    RELATION_MIN_COSINE,
    RELATIONS,
    relation_holds,
    relation_tensor,
)
from curiosity.lang.sampling import sample_balanced
from curiosity.lang.scene import COLORS, DEFAULT_OBJECTS, ObjectAttributes, Scene
from curiosity.lang.text import render_text, render_uniforms

__all__ = [
    "COLORS",
    "DEFAULT_OBJECTS",
    "FAMILIES",
    "NODE_TYPES",
    "RELATIONS",
    "RELATION_MAX_DISTANCE",
    "RELATION_MIN_COSINE",
    "Answerer",
    "CacheInfo",
    "CompiledQuestions",
    "GroundTruthAnswerer",
    "Node",
    "ObjectAttributes",
    "Program",
    "Question",
    "QuestionParseError",
    "Scene",
    "SceneBatch",
    "answer",
    "compile_questions",
    "enumerate_questions",
    "execute",
    "family_for_hops",
    "make_question",
    "parse_question",
    "relation_holds",
    "relation_tensor",
    "relation_triples",
    "render_text",
    "render_uniforms",
    "sample_balanced",
]
