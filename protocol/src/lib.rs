//! Messages and key expressions of the team service (filled by the team-service issue).
