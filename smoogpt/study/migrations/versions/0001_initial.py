"""The first study schema: studies, participants, their planned pairs, and answers.

Revision ID: 0001
Revises:
Create Date: 2025-01-01
"""

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "study_definitions",
        sa.Column("id", sa.String(64), primary_key=True),
        sa.Column("digest", sa.String(64), nullable=False),
        sa.Column("title", sa.String(200), nullable=False),
        sa.Column("definition", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_table(
        "study_participants",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("study_id", sa.String(64), sa.ForeignKey("study_definitions.id"), nullable=False),
        sa.Column("sequence", sa.Integer(), nullable=False),
        sa.Column("token", sa.String(43), nullable=False, unique=True),
        sa.Column("group_index", sa.Integer(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("completed_at", sa.DateTime(timezone=True), nullable=True),
        sa.UniqueConstraint("study_id", "sequence", name="uq_study_participants_sequence"),
    )
    op.create_table(
        "study_assignments",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("participant_id", sa.Integer(), sa.ForeignKey("study_participants.id"), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("public_id", sa.String(43), nullable=False, unique=True),
        sa.Column("kind", sa.String(8), nullable=False),
        sa.Column("prompt_id", sa.String(64), nullable=False),
        sa.Column("left_method", sa.String(64), nullable=False),
        sa.Column("right_method", sa.String(64), nullable=False),
        sa.Column("left_clip", sa.String(64), nullable=False),
        sa.Column("right_clip", sa.String(64), nullable=False),
        sa.Column("broken_side", sa.String(1), nullable=True),
        sa.UniqueConstraint("participant_id", "position", name="uq_study_assignments_position"),
    )
    op.create_table(
        "study_answers",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("assignment_id", sa.Integer(), sa.ForeignKey("study_assignments.id"), nullable=False,
                  unique=True),
        sa.Column("participant_id", sa.Integer(), sa.ForeignKey("study_participants.id"), nullable=False),
        sa.Column("idempotency_key", sa.String(64), nullable=False, unique=True),
        sa.Column("choices", sa.JSON(), nullable=False),
        sa.Column("comment", sa.Text(), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_study_answers_participant", "study_answers", ["participant_id"])


def downgrade() -> None:
    op.drop_index("ix_study_answers_participant", table_name="study_answers")
    op.drop_table("study_answers")
    op.drop_table("study_assignments")
    op.drop_table("study_participants")
    op.drop_table("study_definitions")
