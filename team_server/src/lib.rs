//! Team server (filled by the team-service issue).
