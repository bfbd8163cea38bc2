% The benchtalk knowledge base: the paper's predicates (section 2.4).
%
%   object(Id).                      an object of the cell
%   property(Id, Key, Value).        structural information: color, shape, type, ...
%   property(H, sublocation, Parent) a sublocation (a hole of the cassette)
%
% Positions are not stored here, and neither are spatial relations: the facts below marked
% temporary exist only while one query runs. The reasoner asks the spatial service for
% whole candidate sets at once and asserts what holds, then proves the command's goals
% (shared/goals.py builds them; `benchtalk parse` prints the same goals).
%
%   spatialpos(X, Y, Term, Frame)    X is Term of Y (Y = [A, B] for between) in Frame
%   inregion(X, Region, Frame)       X is in the workbench region
%   spatialrank(Set, Order, Frame, N, X)  X is the N-th of the sorted Set by Order
%                                    (leftmost, ..., closest(Y), farthest(Y))
%   referent(Pronoun, Id)            what it / them / selection refer to at this turn
%   location(P)                      a spot on the bench the reasoner computed (a place)

:- dynamic object/1.
:- dynamic property/3.
:- dynamic spatialpos/4.
:- dynamic inregion/3.
:- dynamic spatialrank/5.
:- dynamic referent/2.
:- dynamic location/1.

% The robot's own frame unless the user said "from my side".
spatialpos(X, Y, Term) :- spatialpos(X, Y, Term, robot).
inregion(X, Region) :- inregion(X, Region, robot).
ranked(Xs, Order, N, X) :- ranked(Xs, Order, N, X, robot).
ranked(Xs, Order, N, X, Frame) :- sort(Xs, Set), spatialrank(Set, Order, Frame, N, X).

% The pronouns.
it(X) :- referent(it, X).
them(X) :- referent(them, X).
selection(X) :- referent(selection, X).

% What may be picked up: manufacturing objects. A workbench, a conveyor, a cassette, a hole
% or the robot may not. A list (pick up all ...) when every one of them may.
pickable(X) :- object(X), property(X, type, manufacturing).
pickup(Xs) :- is_list(Xs), !, Xs \== [], forall(member(X, Xs), pickable(X)).
pickup(X) :- pickable(X).

% What may be selected: any object.
select(Xs) :- is_list(Xs), !, forall(member(X, Xs), object(X)).
select(X) :- object(X).

% Where a picked object may be put: onto a conveyor or the workbench, or into a hole (of its
% shape) or the cassette (into one of its holes).
destination(Y) :- object(Y), property(Y, type, T), memberchk(T, [conveyor, workbench, hole, cassette]).
destination(Y) :- location(Y).
putdown(X, Y) :- pickup(X), destination(Y).
move(Xs, Y) :- pickup(Xs), destination(Y).

% What may be cleared: a place on the bench (its objects are moved out of it).
clear(P) :- location(P).

% The dialogue acts: they act on the dialogue and the queue, not on objects (the reasoner
% carries them out); as goals they hold.
apply_selection.
execute.
cancel.
confirm.
deny.

% A hole fits an object when their shapes agree.
fits(X, H) :- property(H, type, hole), property(X, shape, S), property(H, shape, S).

hole_of(H, C) :- property(H, type, hole), property(H, sublocation, C).

% Which hole each object of a selection goes into ("puts them into the cassette by respecting
% the shapes", the paper's section 3): the cassette's holes that are not Unavailable (taken
% by a queued place, or with something in them), in the order of their numbers; each object,
% in the order given, into the first of them that fits it, which is then taken. Plan pairs
% each object with its hole, or with none when no free hole fits it.
cassette_plan(Objects, Cassette, Unavailable, Plan) :-
    findall(N-H, (hole_of(H, Cassette), \+ memberchk(H, Unavailable), hole_number(H, N)), Keyed),
    msort(Keyed, Sorted),
    pairs_values(Sorted, Free),
    hole_plan(Objects, Free, Plan).

hole_number(H, N) :- property(H, number, N), !.
hole_number(_, 0).

hole_plan([], _, []).
hole_plan([X|Xs], Free, [X-H|Plan]) :-
    take_fitting(X, Free, H, Rest), !,
    hole_plan(Xs, Rest, Plan).
hole_plan([X|Xs], Free, [X-none|Plan]) :-
    hole_plan(Xs, Free, Plan).

take_fitting(X, [H|Hs], H, Hs) :- fits(X, H), !.
take_fitting(X, [H|Hs], F, [H|Rest]) :- take_fitting(X, Hs, F, Rest).
