/*
 * A GameController as a team would trust it: built on the official
 * RoboCupGameControlData.h, it sends control data (PLAYING, the robot not
 * penalised) twice a second to a robot agent on loopback and checks the status
 * packets that come back as the GameController does.
 *
 * Usage: gamecontroller AGENT_PORT RETURN_PORT TEAM PLAYER SECONDS
 * Prints one line: valid and invalid status packets, the last one's content.
 */
#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include "RoboCupGameControlData.h"

int main(int argc, char **argv) {
    if (argc != 6) {
        fprintf(stderr, "usage: %s AGENT_PORT RETURN_PORT TEAM PLAYER SECONDS\n", argv[0]);
        return 64;
    }
    int agent_port = atoi(argv[1]), return_port = atoi(argv[2]);
    uint8_t team = (uint8_t)atoi(argv[3]), player = (uint8_t)atoi(argv[4]);
    int seconds = atoi(argv[5]);

    int s = socket(AF_INET, SOCK_DGRAM, 0);
    struct sockaddr_in own, agent;
    memset(&own, 0, sizeof own);
    own.sin_family = AF_INET;
    own.sin_port = htons((uint16_t)return_port);
    own.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (s < 0 || bind(s, (struct sockaddr *)&own, sizeof own) != 0) {
        perror("bind");
        return 1;
    }
    struct timeval tv = {0, 100000};
    setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    memset(&agent, 0, sizeof agent);
    agent.sin_family = AF_INET;
    agent.sin_port = htons((uint16_t)agent_port);
    agent.sin_addr.s_addr = htonl(INADDR_LOOPBACK);

    struct RoboCupGameControlData data;
    memset(&data, 0, sizeof data);
    memcpy(data.header, GAMECONTROLLER_STRUCT_HEADER, 4);
    data.version = GAMECONTROLLER_STRUCT_VERSION;
    data.playersPerTeam = 5;
    data.competitionPhase = COMPETITION_PHASE_ROUNDROBIN;
    data.competitionType = COMPETITION_TYPE_NORMAL;
    data.state = STATE_PLAYING;
    data.firstHalf = 1;
    data.kickingTeam = team;
    data.secsRemaining = 600;
    data.teams[0].teamNumber = team;
    data.teams[0].messageBudget = 1200;
    data.teams[1].teamNumber = (uint8_t)(team + 1);
    for (int p = 0; p < MAX_NUM_PLAYERS; p++) {
        data.teams[0].players[p].penalty = p < 5 ? PENALTY_NONE : PENALTY_SUBSTITUTE;
        data.teams[1].players[p].penalty = p < 5 ? PENALTY_NONE : PENALTY_SUBSTITUTE;
    }

    int valid = 0, invalid = 0;
    struct RoboCupGameControlReturnData last;
    memset(&last, 0, sizeof last);
    for (int i = 0; i < seconds * 10; i++) {
        if (i % 5 == 0) {
            data.packetNumber++;
            sendto(s, &data, sizeof data, 0, (struct sockaddr *)&agent, sizeof agent);
        }
        struct RoboCupGameControlReturnData r;
        ssize_t n = recv(s, &r, sizeof r, 0);
        if (n < 0) {
            continue;
        }
        if (n == (ssize_t)sizeof r && memcmp(r.header, GAMECONTROLLER_RETURN_STRUCT_HEADER, 4) == 0 &&
            r.version == GAMECONTROLLER_RETURN_STRUCT_VERSION && r.playerNum == player && r.teamNum == team &&
            r.fallen <= 1) {
            valid++;
            last = r;
        } else {
            invalid++;
        }
    }
    printf("status packets: %d valid, %d invalid; last: player %d team %d fallen %d pose %.0f %.0f %.2f ball age %.1f\n",
           valid, invalid, last.playerNum, last.teamNum, last.fallen, last.pose[0], last.pose[1], last.pose[2],
           last.ballAge);
    close(s);
    return valid > 0 && invalid == 0 ? 0 : 1;
}
